"""The contact pattern of one orbit: each mesh's extremes, its crossings of x = +-D per cycle
and their order, and the interior extremum closest to a level (grazing)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEVEL_EPS = 1e-10  # a dense sample this close to x = +-D sits on a located switch, not on a side


@dataclass(frozen=True)
class Contacts:
    """The contact pattern of one orbit: per mesh m (0..N-1 sun meshes, N..2N-1 ring meshes)
    the extremes of its coordinate over the cycle, the crossings of x = +D and x = -D per
    cycle, their order (a cyclic word of (mesh, level) events from t = 0), and the interior
    extremum closest to either level (grazing distance)."""

    x_min: np.ndarray  # (2N,)
    x_max: np.ndarray  # (2N,)
    crossings: np.ndarray  # (2N, 2) int: crossings of +D, of -D per cycle
    sequence: tuple[tuple[int, int], ...]  # (mesh, +1 | -1) in time order
    graze: np.ndarray  # (2N, 2): |interior extremum - level| closest to +D, to -D

    def word(self) -> tuple[tuple[int, ...], ...]:
        """Per mesh, the cyclic word of the levels it crosses (+1 for +D, -1 for -D) as its least
        rotation: the choice of t = 0 and the interleaving of different meshes (no
        bifurcation: crossings of different meshes pass each other smoothly) drop out."""
        meshes = len(self.x_min)
        out = []
        for m in range(meshes):
            s = tuple(level for mesh, level in self.sequence if mesh == m)
            out.append(min((s[i:] + s[:i] for i in range(len(s))), default=()))
        return tuple(out)


def contacts_of(t: np.ndarray, y: np.ndarray, n: int, d1: float, d2: float) -> Contacts:
    """The contact pattern of a dense orbit (step ends and located switches)."""
    meshes = 2 * n
    xm = np.concatenate([y[:, :n], y[:, 2 * n:3 * n]], axis=1)
    vm = np.concatenate([y[:, n:2 * n], y[:, 3 * n:]], axis=1)
    levels = np.array([d1] * n + [d2] * n)
    crossings = np.zeros((meshes, 2), dtype=np.int64)
    events: list[tuple[float, int, int]] = []
    graze = np.full((meshes, 2), np.inf)
    # interior extrema from the cubic Hermite interpolant of (x, v) on each step
    dt = np.diff(t)
    x0, x1, v0, v1 = xm[:-1], xm[1:], vm[:-1], vm[1:]
    turn = (np.sign(v0) * np.sign(v1) < 0) & (dt[:, None] > 0)
    ext_k, ext_m = np.nonzero(turn)
    ext = _hermite_extremum(x0[ext_k, ext_m], v0[ext_k, ext_m], x1[ext_k, ext_m], v1[ext_k, ext_m], dt[ext_k])
    for j, level_sign in enumerate((1.0, -1.0)):
        for m in range(meshes):
            level = level_sign * levels[m]
            s = xm[:, m] - level
            keep = np.abs(s) > LEVEL_EPS
            idx = np.nonzero(keep)[0]
            sg = np.sign(s[idx])
            change = np.nonzero(sg[1:] != sg[:-1])[0]
            crossings[m, j] = len(change)
            for c in change:
                events.append((float(t[idx[c + 1]]), m, int(level_sign)))
            sel = ext_m == m
            if sel.any():
                graze[m, j] = float(np.abs(ext[sel] - level).min())
    events.sort()
    return Contacts(xm.min(axis=0), xm.max(axis=0), crossings, tuple((m, s) for _, m, s in events), graze)


def _hermite_extremum(x0: np.ndarray, v0: np.ndarray, x1: np.ndarray, v1: np.ndarray, h: np.ndarray) -> np.ndarray:
    """x at the zero of the derivative of the cubic Hermite interpolant on [0, h] (v changes sign)."""
    # derivative of the Hermite cubic in th = s / h: a th^2 + b th + c (times 1/h)
    a = 3.0 * (2.0 * (x0 - x1) + h * (v0 + v1))
    b = 2.0 * (3.0 * (x1 - x0) - h * (2.0 * v0 + v1))
    c = h * v0
    with np.errstate(invalid="ignore", divide="ignore"):
        disc = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
        r1 = np.where(np.abs(a) > 1e-300, (-b + disc) / (2 * a), -c / b)
        r2 = np.where(np.abs(a) > 1e-300, (-b - disc) / (2 * a), -c / b)
    th = np.where((r1 >= 0) & (r1 <= 1), r1, r2)
    th = np.clip(np.nan_to_num(th, nan=0.5), 0.0, 1.0)
    h00 = 2 * th**3 - 3 * th**2 + 1
    h10 = th**3 - 2 * th**2 + th
    h01 = -2 * th**3 + 3 * th**2
    h11 = th**3 - th**2
    return h00 * x0 + h10 * h * v0 + h01 * x1 + h11 * h * v1
