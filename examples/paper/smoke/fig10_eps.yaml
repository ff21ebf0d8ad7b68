# The smallest slice of the reproduction (tests/test_reproduction.py): a few values, a few cells.
name: "Fig. 10: eps scan at omega 2.7"
tags: [paper, fig10, smoke]
model: table1
params: {omega: 2.7}
scan: {name: eps, values: [0.005, 0.02, 0.035]}
grid: {x: {coord: x_s, start: 1.0, stop: 1.0, num: 1}, y: {coord: v_s, start: 0.0, stop: 0.0, num: 1}, planets: all}
store: {chunk_scan: 4, chunk_x: 1, chunk_y: 1}
