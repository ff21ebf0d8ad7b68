"""Evidence from a recorded window: the period of a Poincare sequence (strict and loose),
the largest Lyapunov exponent of a constrained tangent with its standard error, invariant
curves (quasi-periodic evidence), and the verdict on a window."""

from __future__ import annotations

import math

import numpy as np

from .cache import kernel
from .layout import M_CHAOTIC, M_QUASIPERIODIC, M_UNDETERMINED, O_LYAP, O_LYAP_ERR, O_REASON, R_CONTRACTING, R_INCONCLUSIVE
from .linalg import _project_on_basis, _scale_of
from .record import _reset_stats
from .step import _advance_period, _bounded


@kernel
def _period_of(points, count, n_max, tol):
    """Smallest n <= n_max with |P[k+n] - P[k]| <= tol * scale for all k; 0 if none."""
    nd = points.shape[1]
    scale = 1.0
    for k in range(count):
        for q in range(nd):
            a = abs(points[k, q])
            if a > scale:
                scale = a
    lim = tol * scale
    for n in range(1, n_max + 1):
        if 2 * n > count:
            break
        ok = True
        for k in range(count - n):
            for q in range(nd):
                if abs(points[k + n, q] - points[k, q]) > lim:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            return n
    return 0


@kernel
def _recent_period(hist, k, n_max, tol):
    """Loose candidate: smallest n whose last n + 1 repeats |P[j] - P[j-n]| (j = k-n..k)
    are all within tol * scale; the history ring holds 2 n_max + 2 points ending at k."""
    length = hist.shape[0]
    nd = hist.shape[1]
    for n in range(1, n_max + 1):
        if k < 2 * n + 1 or 2 * n + 1 > length:
            break
        scale = _scale_of(hist[k % length])
        ok = True
        for j in range(k - n, k + 1):
            a = hist[j % length]
            b = hist[(j - n) % length]
            for q in range(nd):
                if abs(a[q] - b[q]) > tol * scale:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            return n
    return 0


@kernel
def _constrained_direction(n, out):
    """A fixed unit tangent that respects x_s,i + x_r,i = x_s,j + x_r,j (and for the
    velocities), so the Lyapunov estimate never sees the neutral modes."""
    norm = 0.0
    for i in range(n):
        a = 0.37 + 0.11 * i
        b = -0.23 + 0.07 * i
        out[i] = a
        out[2 * n + i] = 0.5 - a
        out[n + i] = b
        out[3 * n + i] = -0.2 - b
    for q in range(4 * n):
        norm += out[q] * out[q]
    norm = math.sqrt(norm)
    for q in range(4 * n):
        out[q] /= norm


@kernel
def _window(n, y, regime, count, g, model, model_lin, locate, ws, cw, tan1, tan1_new, stats, sec, poincare, logs,
            period0, bound, basis):
    """A recorded window of `count` periods: Poincare points, regime statistics, sections,
    and the tangent's logarithmic growth per period (a Lyapunov record). Returns False if
    the state left the bound."""
    nd = 4 * n
    _reset_stats(n, stats)
    direction = tan1[0]
    _constrained_direction(n, direction)
    _project_on_basis(basis, direction)
    empty_dense = np.empty((0, nd + 1))
    for j in range(count):
        _advance_period(n, y, regime, g, model, model_lin, locate, ws, cw, tan1, tan1_new, np.bool_(True), stats, sec,
                        period0 + j, empty_dense, np.int64(0), 0.0)
        if not _bounded(y, bound):
            return False
        for q in range(nd):
            poincare[j, q] = y[q]
        norm = 0.0
        for q in range(nd):
            norm += direction[q] * direction[q]
        norm = math.sqrt(norm)
        if norm > 0.0 and math.isfinite(norm):
            logs[j] = math.log(norm)
            # round-off leaks into the neutral modes, renormalisation would amplify it
            _project_on_basis(basis, direction)
        else:
            logs[j] = 0.0
            _constrained_direction(n, direction)
            _project_on_basis(basis, direction)
    return True


@kernel
def _lyapunov_of(logs, count, T):
    """Exponent per unit time over the record and its standard error from 8 blocks."""
    total = 0.0
    for j in range(count):
        total += logs[j]
    lam = total / (count * T)
    blocks = 8 if count >= 16 else 0
    if blocks == 0:
        return lam, np.inf
    size = count // blocks
    mean = 0.0
    vals = np.empty(blocks)
    for b in range(blocks):
        acc = 0.0
        for j in range(b * size, (b + 1) * size):
            acc += logs[j]
        vals[b] = acc / (size * T)
        mean += vals[b]
    mean /= blocks
    var = 0.0
    for b in range(blocks):
        var += (vals[b] - mean) ** 2
    var /= blocks - 1
    return lam, math.sqrt(var / blocks)


@kernel
def invariant_curve(x, v, count):
    """Positive evidence of a quasi-periodic response: the Poincare points (x, v) lie on q
    closed curves (q = 1..4, visited in turn) around which the map acts as an
    order-preserving circle map (at most one cyclic descent of the image angles, the
    signature of a rotation), with a radius that neither shrinks nor grows over the record
    (a slowly contracting focus also rotates in order). Returns q, or 0 if no evidence."""
    for q in range(1, 5):
        per = count // q
        if per < 16:
            break
        ok = True
        for r in range(q):
            xs = np.empty(per)
            vs = np.empty(per)
            for i in range(per):
                xs[i] = x[r + q * i]
                vs[i] = v[r + q * i]
            cx = xs.mean()
            cv = vs.mean()
            ang = np.empty(per)
            rad = np.empty(per)
            for i in range(per):
                ang[i] = math.atan2(vs[i] - cv, xs[i] - cx)
                rad[i] = math.hypot(vs[i] - cv, xs[i] - cx)
            if rad.mean() <= 1e-9 * max(1.0, abs(cx) + abs(cv)):
                ok = False
                break
            half = per // 2
            first = rad[:half].mean()
            second = rad[half:].mean()
            if abs(second - first) > 0.05 * max(first, second):
                ok = False
                break
            order = np.argsort(ang[: per - 1])
            descents = 0
            for i in range(per - 1):
                a = ang[order[i] + 1]
                b = ang[order[(i + 1) % (per - 1)] + 1]
                if b < a:
                    descents += 1
            if descents > 1:
                ok = False
                break
        if ok:
            return q
    return 0


@kernel
def _classify_window(n, poincare, count, logs, T, chaos_tol, info):
    """Chaotic / quasi-periodic by evidence over a recorded window; 0 (undetermined) with
    the reason otherwise. Returns the motion code."""
    lam, err = _lyapunov_of(logs, count, T)
    info[O_LYAP] = lam
    info[O_LYAP_ERR] = err
    if lam * T > chaos_tol and lam > 3.0 * err:
        return M_CHAOTIC
    if abs(lam * T) <= chaos_tol or abs(lam) <= 3.0 * err:
        if invariant_curve(poincare[:count, 0], poincare[:count, n], count) > 0:
            return M_QUASIPERIODIC
    info[O_REASON] = R_CONTRACTING if lam * T < -chaos_tol else R_INCONCLUSIVE
    return M_UNDETERMINED
