"""Contact events: a mesh's regime from its state, the first crossing of x = +-D within a
step (on the step's cubic Hermite interpolant), and the saltation of the tangents across a
state-triggered switch."""

from __future__ import annotations

from .cache import kernel
from .layout import P_D1, P_D2, W_FA, W_FB, W_FR, W_FS
from .rhs import _rhs


@kernel
def _hermite(x0, v0, x1, v1, h, th):
    th2 = th * th
    th3 = th2 * th
    return (
        (2 * th3 - 3 * th2 + 1) * x0
        + (th3 - 2 * th2 + th) * h * v0
        + (-2 * th3 + 3 * th2) * x1
        + (th3 - th2) * h * v1
    )


@kernel
def _first_crossing(x0, v0, x1, v1, h, level):
    """First theta in [0, 1] where the cubic Hermite interpolant of x crosses `level`
    towards the side of x1. A start already on x1's side gives 0: the regime is stale by
    a round-off-sized overshoot of the previous event and switches at once."""
    g_prev = x0 - level
    g_end = x1 - level
    if g_prev == 0.0 or (g_prev > 0.0) == (g_end > 0.0):
        return 0.0
    th_prev = 0.0
    n_scan = 8
    for k in range(1, n_scan + 1):
        th = k / n_scan
        g = _hermite(x0, v0, x1, v1, h, th) - level
        if g == 0.0:
            return th
        if (g > 0.0) != (g_prev > 0.0) and g_prev != 0.0:
            a, b, ga, gb = th_prev, th, g_prev, g
            for _ in range(100):  # Illinois
                m = b - gb * (b - a) / (gb - ga)
                gm = _hermite(x0, v0, x1, v1, h, m) - level
                if gm == 0.0 or abs(b - a) < 1e-15:
                    return m
                if (gm > 0.0) == (gb > 0.0):
                    ga *= 0.5
                else:
                    a, ga = b, gb
                b, gb = m, gm
                if abs(b - a) < 1e-15:
                    break
            return b
        g_prev = g
        th_prev = th
    return 1.0


@kernel(inline="always")
def _earliest_crossing(n, y, ynew, regime, h, d1, d2, cross_th, cross_to):
    """The step y -> ynew (size h) of every mesh checked against its regime: cross_to[m] the
    regime it reaches, cross_th[m] its first crossing (2 if none). Returns (earliest theta,
    its mesh or -1). A mesh whose step is bitwise that of an earlier mesh of its kind (in-phase
    planets with equal states) takes that mesh's crossing: the same numbers, without the
    root find again (it is most of an event's cost: 3 meshes crossing at once is the common
    case of the symmetric initial values of the studies)."""
    th_min = 2.0
    m_min = -1
    for m in range(2 * n):
        q = m if m < n else n + m
        d = d1 if m < n else d2
        r2, level = _violation(ynew[q], regime[m], d)
        cross_th[m] = 2.0
        cross_to[m] = r2
        if r2 != regime[m]:
            th = -1.0
            for m2 in range(0 if m < n else n, m):
                q2 = m2 if m2 < n else n + m2
                if (cross_to[m2] == r2 and regime[m2] == regime[m] and y[q2] == y[q] and y[q2 + n] == y[q + n]
                        and ynew[q2] == ynew[q] and ynew[q2 + n] == ynew[q + n]):
                    th = cross_th[m2]
                    break
            if th < 0.0:
                th = _first_crossing(y[q], y[q + n], ynew[q], ynew[q + n], h, level)
            cross_th[m] = th
            if th < th_min:
                th_min = th
                m_min = m
    return th_min, m_min


@kernel
def _regime_of(x, d):
    if x >= d:
        return 1
    if x <= -d:
        return -1
    return 0


@kernel(inline="always")
def _regimes_from_state(n, y, model, regime):
    for i in range(n):
        regime[i] = _regime_of(y[i], model[P_D1])
        regime[n + i] = _regime_of(y[2 * n + i], model[P_D2])


@kernel
def _violation(x, r, d):
    """(new regime, boundary level) if `x` left regime `r`, else (r, 0)."""
    if r == 1:
        if x < d:
            return 0, d
    elif r == -1:
        if x > -d:
            return 0, -d
    else:
        if x > d:
            return 1, d
        if x < -d:
            return -1, -d
    return r, 0.0


@kernel
def _saltation(n, y, c, regime, m, r_new, model, tan, ws):
    """Tangents across the switch of mesh m (h(y) = x_m -+ D = 0) to regime r_new:
    v <- v + (f+ - f-) (e_q . v) / (e_q . f-), e_q . f- = x_m' at the crossing. The jumps of
    simultaneous switches add (each mesh force depends on its own regime only), so they
    may be applied one after another in any order."""
    if tan.shape[0] == 0:
        return
    nd = 4 * n
    q = m if m < n else n + m
    vel = y[q + n]
    if vel == 0.0:
        return
    fa = ws[W_FA]
    fb = ws[W_FB]
    _rhs(n, y, c, regime, model, ws[W_FS], ws[W_FR], fa)
    old = regime[m]
    regime[m] = r_new
    _rhs(n, y, c, regime, model, ws[W_FS], ws[W_FR], fb)
    regime[m] = old
    for j in range(tan.shape[0]):
        w = tan[j, q] / vel
        if w != 0.0:
            for i in range(nd):
                tan[j, i] += (fb[i] - fa[i]) * w
