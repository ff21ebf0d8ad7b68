"""How a branch is followed: the step control, corrector and event-location settings."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import FieldError
from ..integration import Integration


@dataclass(frozen=True)
class Settings:
    """How a branch is followed (every default is justified in docs/model.md, "Continuation").

    ds/ds_min/ds_max: the arclength step in (z, lam) (z the state's coordinates on the
    constraint subspace), adapted to the corrector's iterations (grow by `grow` below
    `fast_iters`, shrink by half on a failure or a turn of the tangent beyond `max_turn`
    radians). `newton_tol` the corrector's relative residual, `max_iters` its iterations.
    `fd_step` the relative step of the central difference in the parameter. `locate_tol`
    the bracket in arclength left around a located event (bounding its parameter error).

    Event-driven refinement (`locate` on): a step is taken again at half its length, down to
    `event_ds`, while its two ends differ by more than one crossing of the unit circle (the
    count of unstable multipliers and the signs of det(J -+ I), `crossing`), while the
    parameter turns without a multiplier through +1, or while a multiplier within `mu_step`
    of the unit circle at either end changes its modulus by more than `mu_step` (test
    functions near zero resolved in steps of at most mu_step).
    """

    ds: float = 0.01
    ds_min: float = 1e-6
    ds_max: float = 0.05
    grow: float = 1.5
    fast_iters: int = 3
    max_turn: float = 0.3
    max_points: int = 500
    newton_tol: float = 1e-10
    max_iters: int = 8
    fd_step: float = 1e-6
    locate_tol: float = 1e-7
    event_ds: float = 1e-4
    mu_step: float = 0.1
    locate: bool = True
    contacts: bool = True

    def __post_init__(self) -> None:
        for name in ("ds", "ds_min", "ds_max", "grow", "max_turn", "newton_tol", "fd_step", "locate_tol", "event_ds",
                     "mu_step"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise FieldError(name, f"must be a finite number > 0, got {v!r}")
        if not self.ds_min <= self.ds <= self.ds_max:
            raise FieldError("ds", f"must lie in [ds_min, ds_max] = [{self.ds_min}, {self.ds_max}], got {self.ds}")
        for name, low in (("max_points", 1), ("max_iters", 1), ("fast_iters", 1)):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= low):
                raise FieldError(name, f"must be an integer >= {low}, got {v!r}")


def _settings_and_cfg(settings: dict[str, object]) -> tuple[Settings, Integration]:
    names = set(Settings.__dataclass_fields__)
    st = Settings(**{k: v for k, v in settings.items() if k in names})  # type: ignore[arg-type]
    cfg = Integration(**{k: v for k, v in settings.items() if k not in names})  # type: ignore[arg-type]
    return st, cfg
