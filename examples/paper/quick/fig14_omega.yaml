# Sect. 4.2, Figs. 14-15: eps 0.14, F 0.1, omega decreasing 5 -> 0.1 (99 values),
# initial values Omega = (-3, 3)^2 in (x_s, x_s') for every planet alike, x_r = x_r' = 0, 12 x 12 grid.
name: "Fig. 14: omega scan from 12 x 12 initial values"
tags: [paper, fig14, quick]
model: table1
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, start: 5, stop: 0.1, num: 99}
grid: {x: {coord: x_s, start: -3, stop: 3, num: 12}, y: {coord: v_s, start: -3, stop: 3, num: 12}, planets: all}
max_cells: 14256
