scan: {name: eps, values: [0.01]}
params: {omega: true}
