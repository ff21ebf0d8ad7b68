params: {eps1: 0.1
scan: [
