# Continuation of the period-1 orbit of the Table 1 model at omega = 2.7 in the mesh
# stiffness variation eps (eps1 = eps2) over the scan's range 0.005-0.1, after a small grid.
# With the default step control (docs/model.md, "Continuation") the branch has, in this order:
# a grazing at 0.00525, a Neimark-Sacker at 0.01346 (unstable multipliers 0 -> 2), a grazing
# at 0.01502, a Neimark-Sacker at 0.03575 (2 -> 0) and a period doubling at 0.03826 (0 -> 1),
# where the doubled branch is switched onto.
#   pgt submit examples/orbit_continuation.yaml    (or POST /studies with this body as JSON)
#   GET /studies/{id}/orbit-continuation           (json, format=netcdf, format=png)
name: orbit continuation (Table 1, omega 2.7, eps 0.005-0.1)
params: {omega: 2.7}
scan: {name: eps, start: 0.005, stop: 0.1, num: 4}
grid:
  x: {coord: x_s, start: 1.0, stop: 1.2, num: 2}
  y: {coord: v_s, start: -0.05, stop: 0.05, num: 2}
store: {chunk_scan: 2, chunk_x: 2, chunk_y: 2}
orbit_continuation:
  # the first stored period-1 cell at eps = 0.005 starts Newton; the branch is continued up
  starts: [{at: 0.005, period: 1, direction: up}]
  max_branches: 4
