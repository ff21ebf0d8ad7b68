# Sect. 4.2 / Fig. 14: multi-stability over omega from 60 x 60 initial values
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, start: 5.0, stop: 0.01, num: 500}
max_cells: 1800000  # overnight: ~7 h on 2 cores with the default (shooting) method (docs/performance.md)
grid: {x: {coord: x_s, start: -3, stop: 3, num: 60}, y: {coord: v_s, start: -3, stop: 3, num: 60}, planets: all}
mode: grid
integration: {n_transient: 300, n_record: 64, steps_per_period: 256, early_stop: true}
