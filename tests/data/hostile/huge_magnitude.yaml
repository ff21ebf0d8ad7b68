params: {eps1: 1.0e+308}
