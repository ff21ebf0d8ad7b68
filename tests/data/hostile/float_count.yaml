grid: {x: {coord: x_s, num: 60.0}}
