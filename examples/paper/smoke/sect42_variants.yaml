# The smallest slice of the reproduction (tests/test_reproduction.py): a few values, a few cells.
name: "Sect. 4.2 panel omegas under each model variant (sensitivity), 8 x 8"
tags: [paper, sect42, smoke]
model: table1
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, values: [4.4, 0.82]}
grid: {x: {coord: x_s, start: -3, stop: 3, num: 2}, y: {coord: v_s, start: -3, stop: 3, num: 2}, planets: all}
store: {chunk_scan: 1, chunk_x: 16, chunk_y: 16}
