# The smallest slice of the reproduction (tests/test_reproduction.py): a few values, a few cells.
name: "Fig. 12: F scan at omega 1.0, eps 0.21"
tags: [paper, fig12, smoke]
model: table1
params: {omega: 1.0, eps1: 0.21, eps2: 0.21}
scan: {name: F, values: [0.28, 0.245]}
grid: {x: {coord: x_s, start: 1.0, stop: 1.0, num: 1}, y: {coord: v_s, start: 0.0, stop: 0.0, num: 1}, planets: all}
store: {chunk_scan: 4, chunk_x: 1, chunk_y: 1}
