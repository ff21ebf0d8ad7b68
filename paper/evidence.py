"""What one finished study says at a scan value: its attractors with their basin fractions,
periods and rates, in the terms the paper's statements use."""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

import numpy as np

from pgtcore import Reason

from worker import queries
from worker.attractors import Attractor  # one Attractor: the catalogue's, read back from a store

# An attractor reached from less than this share of the initial values is reported but not
# counted as one of the "coexisting responses" a claim names (a 32 x 32 grid: 10 cells).
MIN_SHARE = 0.01


class StudyView:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.ds = queries.open_study(str(path))  # any store format, the generic axes
        self.spec: dict = self.ds.attrs["spec"] if isinstance(self.ds.attrs["spec"], dict) else json.loads(
            self.ds.attrs["spec"])
        self.values = self.ds.scan.values.astype(float)
        names = ["motion", "period", "dsr", "dir", "bdir", "label", "grazing", "separation", "backside", "reason"]
        self.cells = {n: self.ds[n].values.reshape(len(self.values), -1) for n in names}
        cat = ["scan", "label", "branch", "response", "motion", "period", "fraction", "dsr", "grazing",
               "spectral_radius"]
        self.catalogue = {n: self.ds[f"attractor_{n}"].values for n in cat if f"attractor_{n}" in self.ds}
        # a store with fates (format 5 on): the basin fractions as t -> infinity, the cells past
        # their predictability horizon counted through their sets' exit distributions; their
        # labels (-4) name no attractor, so the stored labels' fractions would call them unresolved
        self.asymptotic = "attractor_fraction_asymptotic" in self.ds
        if self.asymptotic:
            self.catalogue["fraction"] = self.ds.attractor_fraction_asymptotic.values
        self._states = self.ds["attractor_state"].values if "attractor_state" in self.ds else None

    @property
    def code_version(self) -> str:
        return str(self.ds.attrs.get("code_version", "?"))

    def unstable_only(self, value: float) -> float:
        """Share of the initial values whose cell ended on (or near) periodic orbits that
        shooting found unstable only (pgtcore.Reason.UNSTABLE_ONLY = 3)."""
        k = self.index(value)
        return float(((self.cells["motion"][k] == 0) & (self.cells["reason"][k] == Reason.UNSTABLE_ONLY)).mean())

    @property
    def backlash(self) -> float:
        base = self.ds.attrs.get("base_params")
        base = base if isinstance(base, dict) else json.loads(base or "{}")
        return float(base.get("D1", 1.0))

    @property
    def scan_name(self) -> str:
        return self.spec["scan"]["name"]

    def index(self, value: float) -> int:
        k = int(np.abs(self.values - value).argmin())
        if abs(self.values[k] - value) > 1e-9 * max(1.0, abs(value)):
            raise KeyError(f"{self.scan_name} = {value:g} is not a value of {self.path.name}")
        return k

    def attractors(self, value: float) -> list[Attractor]:
        """The attractors at the scan value (largest basin first)."""
        k = self.index(value)
        sel = np.nonzero(self.catalogue["scan"] == k)[0]
        labels = self.cells["label"][k]
        out = []
        exits = self.ds.exit_label.values[k].ravel() if "exit_label" in self.ds else None
        for i in sel:
            members = labels == self.catalogue["label"][i]
            if not members.any() and exits is not None:  # its basin all past the horizon: the followed cells that went there
                members = exits == self.catalogue["label"][i]
            mean = lambda name: float(np.nanmean(self.cells[name][k][members])) if members.any() else float("nan")  # noqa: E731
            out.append(Attractor(int(self.catalogue["label"][i]), int(self.catalogue["motion"][i]),
                                 int(self.catalogue["period"][i]), fraction=float(self.catalogue["fraction"][i]),
                                 dsr=float(self.catalogue["dsr"][i]), dir=mean("dir"), bdir=mean("bdir"),
                                 branch=int(self.catalogue["branch"][i]), response=int(self.catalogue["response"][i]),
                                 grazing=bool(self.catalogue["grazing"][i]),
                                 radius=float(self.catalogue["spectral_radius"][i]),
                                 state=self._states[i] if self._states is not None else np.empty(0)))
        return sorted(out, key=lambda a: -a.fraction)

    def main(self, value: float) -> list[Attractor]:
        """The attractors with at least MIN_SHARE of the initial values."""
        return [a for a in self.attractors(value) if a.fraction >= MIN_SHARE]

    def unresolved(self, value: float) -> float:
        """Share of the initial values without an attractor (undetermined or unbounded; as t ->
        infinity where the store has its fates)."""
        k = self.index(value)
        if self.asymptotic:
            return float(np.nan_to_num(self.ds.undetermined_fraction_asymptotic.values[k])
                         + np.nan_to_num(self.ds.unbounded_fraction_asymptotic.values[k]))
        return float((self.cells["label"][k] < -1).mean())

    def transient(self, value: float) -> float:
        """Share of the initial values still chaotic at the budget while their set kept
        escaping (pgtcore.Reason.TRANSIENT): chaotic transients, not attractors."""
        k = self.index(value)
        return float(((self.cells["motion"][k] == 0) & (self.cells["reason"][k] == Reason.TRANSIENT)).mean())

    def escape_rate(self, value: float) -> tuple[float, float]:
        """The stored escape rate from the chaotic set at the scan value, and its error."""
        if "escape_rate" not in self.ds:
            return float("nan"), float("nan")
        k = self.index(value)
        return float(self.ds.escape_rate.values[k]), float(self.ds.escape_rate_err.values[k])

    def describe(self, value: float) -> str:
        parts = [f"{a.name} {a.fraction:.0%} (DSR {a.dsr:.3f}, DIR {a.dir:.3f}, BDIR {a.bdir:.3f})"
                 for a in self.attractors(value)]
        transient = self.transient(value)
        if transient > 0:
            kappa, err = self.escape_rate(value)
            parts.append(f"chaotic transient {transient:.0%} (escape rate {kappa:.2g} +- {err:.1g} per period)")
        rest = self.unresolved(value) - transient
        if rest > 1e-12:
            parts.append(f"not resolved {rest:.0%}")
        return "; ".join(parts) or "nothing"

    # -- along the scan -----------------------------------------------------------------
    def mean(self, name: str) -> np.ndarray:
        """Mean over the initial values of a cell variable along the scan."""
        v = self.cells[name].astype(float)
        return np.array([np.nanmean(r) if np.isfinite(r).any() else np.nan for r in v])

    def any_cell(self, predicate) -> np.ndarray:
        return np.array([bool(predicate(k)) for k in range(len(self.values))])

    @cached_property
    def names(self) -> list[set[str]]:
        """The names of the main attractors at every scan value."""
        return [{a.name for a in self.main(v)} for v in self.values]
