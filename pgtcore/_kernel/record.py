"""A cell's statistics over a recorded window: time in each regime of every mesh, the
x_s1 range and the grazing distance (layout in layout.py, ST_*)."""

from __future__ import annotations

import math

import numpy as np
from numba import literally

from .cache import kernel
from .events import _hermite
from .layout import BACK, DRIVE, GAP, P_D1, ST_GRAZE, ST_PI_B, ST_PI_S, ST_SECTIONS, ST_XS1_MAX, ST_XS1_MIN


@kernel
def _reset_stats(n, stats):
    """Empty statistics: no time in any regime, an empty x_s1 range, no crossings."""
    for q in range(6 * n):
        stats[q] = 0.0
    stats[6 * n + ST_XS1_MIN] = np.inf
    stats[6 * n + ST_XS1_MAX] = -np.inf
    stats[6 * n + ST_PI_S] = 0.0
    stats[6 * n + ST_PI_B] = 0.0
    stats[6 * n + ST_GRAZE] = np.inf
    stats[6 * n + ST_SECTIONS] = 0.0


@kernel
def _record(n, y0, y1, h, regime, model, stats):
    """Accumulate regime times (all meshes), the x_s1 range and the grazing distance (the
    closest interior extremum of x_s1 to +-D1) over an accepted substep."""
    literally(n)
    for m in range(2 * n):
        r = regime[m]
        col = DRIVE if r == 1 else (BACK if r == -1 else GAP)
        stats[m * 3 + col] += h
    x0, v0, x1, v1 = y0[0], y0[n], y1[0], y1[n]
    lo = 6 * n + ST_XS1_MIN
    hi = 6 * n + ST_XS1_MAX
    for x in (x0, x1):
        if x < stats[lo]:
            stats[lo] = x
        if x > stats[hi]:
            stats[hi] = x
    if v0 * v1 < 0.0:
        a = 6.0 * (x0 - x1) + 3.0 * h * (v0 + v1)
        b = -6.0 * (x0 - x1) - 4.0 * h * v0 - 2.0 * h * v1
        cc = h * v0
        r0 = -1.0
        r1 = -1.0
        if abs(a) < 1e-300:
            if b != 0.0:
                r0 = -cc / b
        else:
            disc = b * b - 4 * a * cc
            if disc >= 0.0:
                sq = math.sqrt(disc)
                r0 = (-b + sq) / (2 * a)
                r1 = (-b - sq) / (2 * a)
        d1 = model[P_D1]
        for th in (r0, r1):
            if 0.0 < th < 1.0:
                x = _hermite(x0, v0, x1, v1, h, th)
                if x < stats[lo]:
                    stats[lo] = x
                if x > stats[hi]:
                    stats[hi] = x
                g = min(abs(x - d1), abs(x + d1))
                if g < stats[6 * n + ST_GRAZE]:
                    stats[6 * n + ST_GRAZE] = g
