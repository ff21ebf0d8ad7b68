# Figs. 16-17: basins and coexisting orbits at the Fig. 16 panel omegas:
# eps 0.14, F 0.1, Omega = (-3, 3)^2, 32 x 32 initial values.
name: "Figs. 16-17, 32 x 32"
tags: [paper, fig17, quick]
model: table1
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, values: [4.4, 4.14, 4.08, 4.02, 3.65, 3.5, 3.2, 2.9, 2.74, 2.64, 2.4, 2.25, 2.05, 1.4, 0.82]}
grid: {x: {coord: x_s, start: -3, stop: 3, num: 32}, y: {coord: v_s, start: -3, stop: 3, num: 32}, planets: all}
store: {chunk_scan: 1, chunk_x: 16, chunk_y: 16}
