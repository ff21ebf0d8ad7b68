# omega so small that 2 pi / omega overflows: refused naming the value and the lower bound, not "omega >= nan"
scan: {name: omega, values: [4.4, 1.0e-308]}
grid:
  x: {coord: x_s, num: 2}
  y: {coord: v_s, num: 2}
