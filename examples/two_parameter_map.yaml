# A two-parameter map: omega x eps at Table 1's other parameters (the
# project's reading, model table1: F = 0.18, zeta = 0.06, ...) on two initial values of
# planet 1 (all planets alike): near the equilibrium (x_s1 = 0) and a large sun-mesh
# deflection (x_s1 = 2.5), both at rest. 40 x 40 x 2 = 3,200 cells at the default budgets
# (transient_budget 5000 periods, 64 recorded). docs/performance.md has its time.
name: omega x eps map (Table 1, two initial values)
scan: {name: omega, start: 2.0, stop: 5.0, num: 40}
scan2: {name: eps, start: 0.01, stop: 0.2, num: 40}
grid:
  x: {coord: x_s, start: 0.0, stop: 2.5, num: 2}
  y: {coord: v_s, start: 0.0, stop: 0.0, num: 1}
store: {chunk_scan: 8, chunk_x: 2, chunk_y: 1}
