"""The scan axes (`scan:`, `scan2:`): the scanned parameter and its values."""

from __future__ import annotations

import numpy as np
from pydantic import Field, model_validator

from .common import _bounded, _Strict

SCAN_ALIASES = {"eps": ("eps1", "eps2"), "F": ("F1", "F2"), "zeta": ("zeta_s", "zeta_r"),
                "D": ("D1", "D2"), "mu": ("mu_s", "mu_r")}
SCAN_POINT = "scan_point"  # the store's flattened scan dimension of a two-parameter map


class ScanSpec(_Strict):
    """The parameter axis. Values are taken in the order given (the direction matters in
    continuation mode): `start` > `stop` scans downwards."""

    name: str = Field(default="omega", description="the scanned model parameter (a real field of params, see "
                      "`params`), or an alias setting a pair alike: eps (eps1, eps2), F (F1, F2), zeta (zeta_s, "
                      "zeta_r), D (D1, D2), mu (mu_s, mu_r)", examples=["omega", "eps", "F"])
    start: float | None = Field(default=None, description="first value (with stop and num: a linspace)")
    stop: float | None = Field(default=None, description="last value")
    num: int | None = Field(default=None, ge=1, le=1_000_000, description="number of values")
    values: list[float] | None = Field(default=None, description="explicit values, in scan order "
                                       "(instead of start/stop/num)", examples=[[4.4, 4.14]])

    @model_validator(mode="after")
    def _one_form(self) -> "ScanSpec":
        linspace = (self.start, self.stop, self.num)
        if self.values is not None:
            if any(v is not None for v in linspace):
                raise ValueError("give either values or start/stop/num, not both")
            if not self.values:
                raise ValueError("values must not be empty")
            if not all(np.isfinite(self.values)):
                raise ValueError("values must be finite")
            for v in self.values:
                _bounded(v, "scan value")
        elif any(v is None for v in linspace):
            raise ValueError("give start, stop and num (or values)")
        else:
            assert self.start is not None and self.stop is not None  # all given (above)
            if not (np.isfinite(self.start) and np.isfinite(self.stop)):
                raise ValueError("start and stop must be finite")
            _bounded(self.start, "start")
            _bounded(self.stop, "stop")
        return self

    def array(self) -> np.ndarray:
        if self.values is not None:
            return np.asarray(self.values, dtype=float)
        assert self.start is not None and self.stop is not None and self.num is not None  # validated
        return np.linspace(self.start, self.stop, self.num)

    @property
    def targets(self) -> tuple[str, ...]:
        """The Params fields the scan sets (eps sets eps1 and eps2 alike)."""
        return SCAN_ALIASES.get(self.name, (self.name,))
