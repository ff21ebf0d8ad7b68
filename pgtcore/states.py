"""Initial states and the subspaces the analyses work in: the kinematic constraint that
Eq. (18) conserves, the planet-symmetric invariant subspace, and the checks on given states."""

from __future__ import annotations

import functools
import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from .errors import FieldError
from .integration import Integration
from .mesh import mesh_tables
from .params import Params
from .vocabulary import constraint_violation


@functools.lru_cache(maxsize=16)
def constraint_basis(n: int) -> np.ndarray:
    """Orthonormal rows spanning {y : x_s,i + x_r,i = x_s,j + x_r,j and the same for the
    velocities}: 2N + 2 directions; the 2(N - 1) neutral ones are left out."""
    rows = []
    for off in (0, n):
        for i in range(1, n):
            c = np.zeros(4 * n)
            c[off + i] = c[2 * n + off + i] = 1.0
            c[off] = c[2 * n + off] = -1.0
            rows.append(c)
    if not rows:
        return np.eye(4 * n)
    _, s, vt = np.linalg.svd(np.array(rows))
    rank = int((s > 1e-12).sum())
    basis = np.ascontiguousarray(vt[rank:])
    basis.setflags(write=False)
    return basis


@functools.lru_cache(maxsize=16)
def symmetric_basis(n: int) -> np.ndarray:
    """Orthonormal rows spanning the states with every planet alike: 4 directions (x_s, x_s',
    x_r, x_r' of all planets together), inside the constraint subspace."""
    basis = np.zeros((4, 4 * n))
    for block in range(4):
        basis[block, block * n:(block + 1) * n] = 1.0 / math.sqrt(n)
    basis.setflags(write=False)
    return basis


def state_basis(params: Params, cfg: Integration, y0: np.ndarray | None = None) -> np.ndarray:
    """The subspace Newton, the multipliers and the Lyapunov exponent work in. The
    symmetric one is invariant only when the planets' meshes are in phase and the states
    have every planet alike; anything else is refused (field `subspace`)."""
    n = params.n_planets
    if cfg.subspace == "constraint":
        return constraint_basis(n)
    tables = mesh_tables(params)
    if np.ptp(tables.sun_phases) > 1e-12 or np.ptp(tables.ring_phases) > 1e-12:
        raise FieldError("subspace", "'symmetric' needs the planets' meshes in phase (sun and ring mesh phases "
                         "equal for every planet)")
    if y0 is not None:
        blocks = np.asarray(y0, dtype=float).reshape(len(y0), 4, n)
        if np.abs(blocks - blocks[:, :, :1]).max(initial=0.0) > 1e-12 * max(1.0, np.abs(blocks).max(initial=0.0)):
            raise FieldError("subspace", "'symmetric' needs every planet alike in the initial states (planets: all)")
    return symmetric_basis(n)


def check_states(p: Params, y0: np.ndarray, *, atol: float = 1e-9) -> np.ndarray:
    """Validate initial states: shape (cells, 4N), finite, and on the kinematic constraint
    x_s,i + x_r,i = x_s,j + x_r,j (same for velocities) that Eq. (18) conserves."""
    y0 = np.ascontiguousarray(np.asarray(y0, dtype=np.float64))
    n = p.n_planets
    if y0.ndim == 1:
        y0 = y0[None, :]
    if y0.ndim != 2 or y0.shape[1] != 4 * n:
        raise FieldError("y0", f"expected shape (cells, {4 * n}), got {y0.shape}")
    if not np.isfinite(y0).all():
        raise FieldError("y0", "contains NaN or infinite values")
    bad = constraint_violation(y0, n, atol)
    if bad.size:
        raise FieldError(
            "y0", f"cell {bad[0]} violates the kinematic constraint x_s,i + x_r,i = x_s,j + x_r,j "
            "(and for velocities); such states never converge (docs/model.md). "
            "Build states with pgtcore.initial_states."
        )
    return y0


def initial_states(
    p: Params,
    x_s: ArrayLike,
    v_s: ArrayLike,
    x_r: float = 0.0,
    v_r: float = 0.0,
    planets: Literal["all", "first"] = "all",
    x_s_others: float = 0.0,
    v_s_others: float = 0.0,
) -> np.ndarray:
    """Initial states (cells, 4N) from planet-1 coordinates (x_s, v_s).

    'all' gives every planet the same (x_s, v_s, x_r, v_r) (Sect. 4.2's Omega). 'first'
    perturbs planet 1 physically: the other planets sit at (x_s_others, v_s_others, x_r, v_r)
    and planet 1's ring coordinates move opposite to its sun coordinates, so
    x_s1 + x_r1 = x_s_others + x_r holds.
    """
    x_s = np.atleast_1d(np.asarray(x_s, dtype=float))
    v_s = np.atleast_1d(np.asarray(v_s, dtype=float))
    x_s, v_s = np.broadcast_arrays(x_s, v_s)
    n = p.n_planets
    y = np.empty((x_s.size, 4 * n))
    if planets == "all":
        y[:, :n] = x_s.reshape(-1, 1)
        y[:, n : 2 * n] = v_s.reshape(-1, 1)
        y[:, 2 * n : 3 * n] = x_r
        y[:, 3 * n :] = v_r
    elif planets == "first":
        y[:, :n] = x_s_others
        y[:, n : 2 * n] = v_s_others
        y[:, 2 * n : 3 * n] = x_r
        y[:, 3 * n :] = v_r
        y[:, 0] = x_s.ravel()
        y[:, n] = v_s.ravel()
        y[:, 2 * n] = x_r + x_s_others - x_s.ravel()
        y[:, 3 * n] = v_r + v_s_others - v_s.ravel()
    else:
        raise FieldError("planets", f"must be 'all' or 'first', got {planets!r}")
    return y
