# Sect. 4.2, Figs. 14-15: eps 0.14, F 0.1, omega decreasing 5 -> 0.01 (500 values),
# initial values Omega = (-3, 3)^2 in (x_s, x_s') for every planet alike, x_r = x_r' = 0, 60 x 60 grid.
name: "Fig. 14: omega scan from 60 x 60 initial values"
tags: [paper, fig14, full]
model: table1
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, start: 5, stop: 0.01, num: 500}
grid: {x: {coord: x_s, start: -3, stop: 3, num: 60}, y: {coord: v_s, start: -3, stop: 3, num: 60}, planets: all}
max_cells: 1800000
