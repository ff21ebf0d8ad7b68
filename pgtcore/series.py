"""One cell's time series: dense samples from a state (phase portraits), the stroboscopic
replay of a transient, and `trajectory` (classify, then draw the attractor)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernel as K
from .errors import FieldError
from .evaluate import Evaluation, evaluate
from .integration import Integration, prepare
from .params import Params
from .states import check_states


@dataclass(frozen=True)
class Trajectory:
    t: np.ndarray  # (samples,) dimensionless time, step ends and located events
    y: np.ndarray  # (samples, 4N)
    poincare: np.ndarray  # (n_periods, 4N) states at t = k T over the dense window
    period: int
    motion: int
    lyapunov: float
    evaluation: Evaluation  # the cell's full classification

    def __getitem__(self, key: str) -> object:
        return getattr(self, key)


def _one_cell(params: Params, y: np.ndarray, field: str, n_periods: object, low: int, high: int) -> np.ndarray:
    """One checked state (1, 4N) and a period count in [low, high], or a FieldError naming
    what is wrong: the shared guard of the single-cell entry points."""
    y = check_states(params, y)
    if y.shape[0] != 1:
        raise FieldError(field, f"one state, got {y.shape[0]}")
    if not (isinstance(n_periods, (int, np.integer)) and not isinstance(n_periods, bool)
            and low <= n_periods <= high):
        raise FieldError("n_periods", f"must be an integer in [{low}, {high}], got {n_periods!r}")
    return y


def dense_series(params: Params, state: np.ndarray, n_periods: int, *, t0: float = 0.0,
                 **settings: object) -> tuple[np.ndarray, np.ndarray]:
    """Dense samples (t, y) over `n_periods` from `state` at time `t0` (step ends and located
    contact switches), without classifying anything: drawing a stored cell's attractor
    from its stored final state."""
    state = _one_cell(params, state, "state", n_periods, 1, 4096)
    cfg = Integration(**settings)  # type: ignore[arg-type]
    prep = prepare(params, cfg)
    n = params.n_planets
    capacity = int(n_periods) * (len(prep.grid.tau0) + 4 * K.MAX_EVENTS_PER_STEP) + 1
    dense = np.empty((capacity, 4 * n + 1))
    count = K.dense_periods(n, state[0], int(n_periods), prep.g, prep.model, prep.model_lin, cfg.event_location,
                            cfg.bound, dense, float(t0))
    return dense[:count, 0].copy(), dense[:count, 1:].copy()


def stroboscopic(params: Params, y0: np.ndarray, n_periods: int, **settings: object) -> np.ndarray:
    """The states at t = k T, k = 1..n_periods, from one initial state: the transient replayed
    as `evaluate` integrated it (the same steps and contact switches; the trajectory never
    depends on the tangents, records or Newton solves beside it). Replaying a shooting cell's
    `transient_periods` from its initial state ends on its `final_state` (non-periodic cells)
    or next to its orbit (periodic cells). Rows after a divergence are NaN."""
    y0 = _one_cell(params, y0, "y0", n_periods, 0, 1_000_000)
    cfg = Integration(**settings)  # type: ignore[arg-type]
    prep = prepare(params, cfg)
    out = np.full((int(n_periods), y0.shape[1]), np.nan)
    if n_periods:
        K.poincare_periods(params.n_planets, y0[0], int(n_periods), prep.g, prep.model, prep.model_lin,
                           cfg.event_location, cfg.bound, out)
    return out


def trajectory(params: Params, y0: np.ndarray, *, n_periods: int = 16, **settings: object) -> Trajectory:
    """Dense time series of one cell over `n_periods` on its attractor (after the cell was
    classified like `evaluate` does): phase portraits and time histories."""
    y0 = _one_cell(params, y0, "y0", n_periods, 1, 4096)
    ev = evaluate(params, y0, parallel=False, **settings)
    n = params.n_planets
    start = ev.final_state[0]
    T = 2.0 * np.pi / params.omega
    if not np.isfinite(start).all():
        empty = np.empty((0, 4 * n))
        return Trajectory(np.empty(0), empty, empty, 0, int(ev.motion[0]), float("nan"), ev)
    t0 = float(ev.transient_periods[0]) * T
    t, y = dense_series(params, start[None, :], n_periods, t0=t0, **settings)
    marks = t0 + T * np.arange(1, n_periods + 1)
    idx = np.clip(np.searchsorted(t, marks - 1e-9 * T), 0, len(t) - 1)
    return Trajectory(t=t, y=y, poincare=y[idx], period=int(ev.period[0]), motion=int(ev.motion[0]),
                      lyapunov=float(ev.lyapunov[0]), evaluation=ev)
