# Sect. 4.1.2, Figs. 12-13: omega = 1.0, eps = 0.21, F = F1 = F2 decreasing, Table 1 otherwise.
# 63 F values (step 0.005 plus the Fig. 13 panel values) x 2 initial values.
name: "Fig. 12: F scan at omega 1.0, eps 0.21"
tags: [paper, fig12, quick]
model: table1
params: {omega: 1.0, eps1: 0.21, eps2: 0.21}
scan: {name: F, values: [0.3, 0.295, 0.29, 0.285, 0.28, 0.28, 0.275, 0.27, 0.265, 0.26, 0.255, 0.25, 0.245, 0.245, 0.24, 0.235, 0.23, 0.225, 0.22, 0.22, 0.215, 0.21, 0.205, 0.2, 0.195, 0.19, 0.185, 0.18, 0.175, 0.17, 0.165, 0.16, 0.155, 0.15, 0.145, 0.14, 0.135, 0.13, 0.125, 0.12, 0.115, 0.11, 0.105, 0.1, 0.095, 0.09, 0.085, 0.08, 0.075, 0.07, 0.065, 0.06, 0.055, 0.05, 0.0465, 0.045, 0.04, 0.035, 0.033, 0.03, 0.03, 0.025, 0.02]}
grid: {x: {coord: x_s, start: 0.5, stop: 1.5, num: 2}, y: {coord: v_s, start: 0.0, stop: 0.0, num: 1}, planets: all}
store: {chunk_scan: 4, chunk_x: 2, chunk_y: 1}
