# A first study: basins of attraction at two mesh frequencies of the Fig. 17 case
# (eps = 0.14, F = 0.1) on a 40 x 40 grid of planet-1 initial values (x_s1, v_s1):
# 2 x 40 x 40 = 3,200 cells. docs/performance.md has the time it took.
name: first study (Fig. 17 case, two frequencies)
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, values: [4.4, 4.14]}
grid:
  x: {coord: x_s, start: -3, stop: 3, num: 40}
  y: {coord: v_s, start: -3, stop: 3, num: 40}
