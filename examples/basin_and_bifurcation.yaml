# The study of examples/basin_and_bifurcation.ipynb: six mesh frequencies of the Fig. 17
# case (eps = 0.14, F = 0.1) on an 8 x 8 grid of planet-1 initial values: 384 cells.
# Larger grids (num: 40 and more) give the paper's pictures; they take longer.
name: basin and bifurcation (notebook example)
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, start: 4.5, stop: 4.0, num: 6}
grid:
  x: {coord: x_s, start: -3, stop: 3, num: 8}
  y: {coord: v_s, start: -3, stop: 3, num: 8}
store: {chunk_scan: 1, chunk_x: 8, chunk_y: 8}
