scan: {name: omega, values: [.inf]}
