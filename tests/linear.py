"""Linear-theory references for the constant-stiffness, frictionless model (Eq. 18 with
h = 1, k_s = 1, k_r = r), written independently of pgtcore's kernel."""

from __future__ import annotations

import numpy as np


def coupling(o_s: float, o_p: float, o_c: float, n: int) -> np.ndarray:
    """A in  d''(delta_s, delta_r) + A (F_s, F_r) = (F1, F2)  for in-phase planets."""
    return np.array([[o_s * n + o_p, o_c * n - o_p], [o_c * n - o_p, o_c * n + o_p]])


def static_deflection(p) -> np.ndarray:
    """Drive-side deflections beyond the backlash (x_s - D1, x_r - D2) at rest."""
    a = coupling(p.o_s, p.o_p, p.o_c, p.n_planets)
    k = np.diag([1.0, p.ring_stiffness_ratio])
    return np.linalg.solve(a @ k, [p.F1, p.F2])


def frequency_response(p, omega: float) -> np.ndarray:
    """Complex amplitudes of (delta_s, delta_r) for the forcing -eps w^2 cos(w t)."""
    a = coupling(p.o_s, p.o_p, p.o_c, p.n_planets)
    z = np.diag([1.0 + 1j * omega * p.zeta_s, p.ring_stiffness_ratio + 1j * omega * p.zeta_r])
    dyn = -(omega**2) * np.eye(2) + a @ z
    return np.linalg.solve(dyn, [-p.eps1 * omega**2, -p.eps2 * omega**2])


def jacobian(p) -> np.ndarray:
    """First-order system matrix of the full 4N-state linear model in drive-side contact."""
    n = p.n_planets
    r = p.ring_stiffness_ratio
    jac = np.zeros((4 * n, 4 * n))
    for i in range(n):
        jac[i, n + i] = 1.0
        jac[2 * n + i, 3 * n + i] = 1.0
    for i in range(n):  # d(accel)/d(state) through F_s,j = x_s,j + zeta v_s,j, F_r,j = r x_r,j + zeta v_r,j
        for j in range(n):
            same = 1.0 if i == j else 0.0
            cs = p.o_s + p.o_p * same  # x_s eq: o_s sum F_s + o_p F_s,i
            cr = p.o_c - p.o_p * same  # x_s eq: o_c sum F_r - o_p F_r,i
            ds = p.o_c - p.o_p * same  # x_r eq: o_c sum F_s - o_p F_s,i
            dr = p.o_c + p.o_p * same  # x_r eq: o_c sum F_r + o_p F_r,i
            jac[n + i, j] = -cs
            jac[n + i, n + j] = -cs * p.zeta_s
            jac[n + i, 2 * n + j] = -cr * r
            jac[n + i, 3 * n + j] = -cr * p.zeta_r
            jac[3 * n + i, j] = -ds
            jac[3 * n + i, n + j] = -ds * p.zeta_s
            jac[3 * n + i, 2 * n + j] = -dr * r
            jac[3 * n + i, 3 * n + j] = -dr * p.zeta_r
    return jac
