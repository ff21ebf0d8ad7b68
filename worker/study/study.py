"""A validated study: the spec resolved against pgtcore (parameters per scan value, initial
states per tile) and its block layout."""

from __future__ import annotations

import dataclasses
import difflib
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

import pgtcore
from pgtcore.errors import FieldError
from pgtcore.vocabulary import state_index
from api.spec import MAX_MAGNITUDE, SCAN_ALIASES, StudySpec, load_spec

from . import units
from .errors import SpecError
from .initial_values import InitialValues, initial_values

_PERIOD_ONLY = {"omega", "eps1", "eps2", "F1", "F2", "D1", "D2"}  # leave the natural frequencies alone
# the most RK4 steps of one period a study may need: exactly representable in float64 and
# far from int64's end, so no step count (times cells, periods) wraps around unseen
MAX_STEPS_PER_PERIOD = 2**53


def _kinds() -> dict[str, str]:
    """Params field -> the one scalar kind a spec may give it: float, int, bool, str, or
    "" for fields a spec cannot set (tuples). From the annotations, so it follows pgtcore."""
    kinds = {}
    for f in dataclasses.fields(pgtcore.Params):
        t = str(f.type)
        if "tuple" in t:
            kinds[f.name] = ""
        elif "float" in t:
            kinds[f.name] = "float"
        elif "bool" in t:
            kinds[f.name] = "bool"
        elif "int" in t:
            kinds[f.name] = "int"
        elif "str" in t:
            kinds[f.name] = "str"
        else:
            kinds[f.name] = ""
    return kinds


def _kind_ok(kind: str, value: object) -> bool:
    if isinstance(value, bool):
        return kind == "bool"
    if kind == "float":
        return isinstance(value, (int, float))
    return {"int": int, "str": str}.get(kind) is not None and isinstance(value, {"int": int, "str": str}[kind])


# Model-level checks of a spec section whose code lives with its computation on a floor above
# this one: `orbit_continuation` (worker/run/orbit_continuation.py's `validate`, registered
# when worker.run is imported: the service, the CLI and the campaign import it before they
# validate a spec). This floor imports nothing above it; a process that never imports
# worker.run (a reader of stores, whose specs were validated when submitted) skips them.
SECTION_CHECKS: dict[str, Callable[["Study"], None]] = {}


def register_section_check(section: str, check: Callable[["Study"], None]) -> None:
    """`check(study)` raises SpecError where the spec's `section` is wrong for the model."""
    SECTION_CHECKS[section] = check


def _suggest(name: str, known: list[str]) -> str:
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    if not close:
        # case slips (f1 for F1, Omega) score low on the ratio but are the commonest typo
        close = [k for k in known if k.lower() == name.lower()]
    return f"; did you mean {' or '.join(close)}?" if close else ""


def _raise_all(errors: list[tuple[str, str]]) -> None:
    if errors:
        raise SpecError(errors[0][0], errors[0][1], errors[1:])


@dataclass(frozen=True)
class Study:
    spec: StudySpec

    @classmethod
    def from_spec(cls, spec: StudySpec | str | dict) -> "Study":
        spec = spec if isinstance(spec, StudySpec) else load_spec(spec)
        study = cls(spec)
        study.validate()
        return study

    # -- parameters ---------------------------------------------------------------------
    @cached_property
    def base(self) -> pgtcore.Params:
        kinds = _kinds()
        settable = sorted(k for k, v in kinds.items() if v)
        errors: list[tuple[str, str]] = []
        for key, value in self.spec.params.items():
            if key not in kinds:
                errors.append((f"params.{key}", "not a model parameter" + _suggest(key, settable)))
            elif not kinds[key]:
                errors.append((f"params.{key}", "cannot be set in a study spec"))
            elif not _kind_ok(kinds[key], value):
                errors.append((f"params.{key}", f"must be a {kinds[key]}, got {type(value).__name__} {value!r}"))
            elif isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) > MAX_MAGNITUDE:
                errors.append((f"params.{key}", f"{value:g} is out of range (|x| <= {MAX_MAGNITUDE:g})"))
            elif isinstance(value, str) and len(value) > 64:
                errors.append((f"params.{key}", "longer than 64 characters"))
        try:
            preset = pgtcore.preset_fields(self.spec.model)
        except pgtcore.ParameterError as err:
            errors.insert(0, ("model", err.message))
            preset = {}
        derived = self._derived(preset, errors)
        _raise_all(errors)
        try:
            return pgtcore.Params(**{**preset, **derived, **self.spec.params})
        except pgtcore.ParameterError as err:
            # Params stops at the first bad value: try each value alone against its own range
            # so that every bad one is reported (only when the whole set fails, so that a
            # value valid together with another one is never reported)
            errors = [(f"params.{err.field}", err.message)]
            for key, value in self.spec.params.items():
                try:
                    pgtcore.Params(**{**preset, key: value})
                except pgtcore.ParameterError as one:
                    if f"params.{one.field}" not in dict(errors):
                        errors.append((f"params.{one.field}", one.message))
                except (TypeError, ValueError, OverflowError, ZeroDivisionError):
                    pass
            _raise_all(errors)
            raise  # unreachable: errors is never empty
        except (TypeError, ValueError, OverflowError, ZeroDivisionError) as err:
            raise SpecError("params", f"{type(err).__name__}: {err}") from None

    def _derived(self, preset: dict, errors: list[tuple[str, str]]) -> dict:
        """The parameters the physical section derives (worker/study/units.py); a derived parameter
        that params or the scan also sets is an error at the physical field."""
        if self.spec.physical is None:
            return {}
        sources = units.derived_fields(self.spec.physical)
        for name, field in sources.items():
            if name in self.spec.params:
                errors.append((field, f"derives {name}, which params.{name} also sets: give one of them"))
            elif name in self.spec.scan_targets():
                axis = next(a for a in self.spec.scan_axes if name in a.targets)
                errors.append((field, f"derives {name}, which the scan over {axis.name} sets"))
        if errors:
            return {}
        try:
            geometry = pgtcore.Params(**{**preset, **{k: v for k, v in self.spec.params.items()
                                                      if k not in sources}})
        except (pgtcore.ParameterError, TypeError, ValueError):
            return {}  # the params' own error is reported below
        return units.derived_params(self.spec.physical, geometry)

    @cached_property
    def scan_values(self) -> np.ndarray:
        """The first scan parameter at every point of the store's scan dimension (a
        two-parameter map: flattened, scan2-major; `scan_points` has both)."""
        return self.spec.scan_points()[0]

    @cached_property
    def scan_points(self) -> tuple[np.ndarray, ...]:
        return self.spec.scan_points()

    def params_at(self, k: int) -> pgtcore.Params:
        values = {}
        for axis, points in zip(self.spec.scan_axes, self.scan_points):
            values.update({t: float(points[k]) for t in axis.targets})
        return self.base.replace(**values)

    @cached_property
    def continuation_base(self) -> pgtcore.Params:
        """The parameters an orbit continuation in the first scan parameter starts from: the
        base, with a two-parameter map's scan2 at its first value (the first slice, the one
        a start's stored cell is looked up in)."""
        if self.spec.scan2 is None:
            return self.base
        return self.base.replace(**{t: float(self.scan_points[1][0]) for t in self.spec.scan2.targets})

    def slice_of(self, k: int) -> int:
        """The slice of fixed scan2 that scan point k lies in (0 for a one-axis study)."""
        return k // len(self.spec.scan.array())

    def slices(self) -> list[range]:
        """The scan points of every slice of fixed scan2, in order: each is labelled and
        linked along the first scan as a one-axis study would be (one slice: the whole scan)."""
        n = len(self.spec.scan.array())
        return [range(start, start + n) for start in range(0, self.shape[0], n)]

    def validate(self) -> None:
        kinds = _kinds()
        for field, axis in zip(("scan", "scan2"), self.spec.scan_axes):
            for target in axis.targets:
                # only real-valued parameters can be scanned: the scan sets them to floats
                if kinds.get(target) != "float" or target in ("n_planets", "stiffness", "temperature_effect"):
                    real = sorted(k for k, v in kinds.items() if v == "float")
                    raise SpecError(f"{field}.name", f"{axis.name!r} is not a scalar real model parameter"
                                    + _suggest(axis.name, real + list(SCAN_ALIASES)))
        base = self.base
        # Every scalar constraint of Params is an interval: the smallest and the largest
        # scan value decide for all of them (a million-value scan validates in microseconds);
        # a two-parameter map: the four corners
        first = self.spec.scan.array()
        second = self.spec.scan2.array() if self.spec.scan2 is not None else np.zeros(1)
        for j in sorted({int(np.argmin(second)), int(np.argmax(second))}):
            for i in sorted({int(np.argmin(first)), int(np.argmax(first))}):
                try:
                    self.params_at(j * len(first) + i)
                except (pgtcore.ParameterError, TypeError, ValueError, OverflowError, ZeroDivisionError) as err:
                    second_at_fault = self.spec.scan2 is not None and getattr(err, "field", None) in self.spec.scan2.targets
                    field = f"scan2.values[{j}]" if second_at_fault else f"scan.values[{i}]"
                    message = str(err) if isinstance(err, pgtcore.ParameterError) else f"{type(err).__name__}: {err}"
                    raise SpecError(field, message) from None
        for name in self.spec.store.poincare_coords:
            if int(name[3:]) > base.n_planets:
                raise SpecError("store.poincare_coords", f"{name}: there are {base.n_planets} planets")
        integ = self.spec.integration
        self.initial_values.validate(self)
        if integ.subspace == "symmetric":
            try:
                pgtcore.state_basis(base, pgtcore.Integration(subspace="symmetric"))
            except FieldError as err:
                raise SpecError(f"integration.{err.field}", err.message) from None
        if integ.n_record < 2:
            raise SpecError("integration.n_record", "must be >= 2")
        for section, check in SECTION_CHECKS.items():
            if getattr(self.spec, section) is not None:
                check(self)

    # -- cost -----------------------------------------------------------------------------
    def worst_case_periods(self) -> int:
        """Periods one cell may integrate, tangents counted: the whole transient (its budget
        with shooting) plus a recorded window with its tangent; with shooting, a provisional
        chaos verdict adds a window at every doubling stage up to the budget (settle_batch)."""
        integ = self.spec.integration
        if integ.method == "fixed":
            return integ.n_transient + 2 * integ.n_record
        first = max(integ.probe_start + integ.n_record, 1)
        stages = max(0, math.ceil(math.log2(max(integ.transient_budget, first) / first))) + 1
        return integ.transient_budget + 2 * integ.n_record * (stages + 1)

    def steps_per_period(self) -> np.ndarray:
        """RK4 steps per period at every scan value (the step follows the fastest natural
        period, so small omega costs more per period). Computed in float64 and exact Python
        integers, never a wrapping int64: an omega so small that a period needs more than
        MAX_STEPS_PER_PERIOD steps is a SpecError naming the value and the lower bound."""
        cfg = pgtcore.Integration(**self.spec.integration.kernel_settings())
        if set(self.spec.scan_targets()) <= _PERIOD_ONLY:  # one eigenvalue problem for the whole scan
            base = self.params_at(0)
            h_max = 2 * np.pi / pgtcore.fastest_natural_frequency(base) / cfg.steps_per_natural_period
            omega = next((points for axis, points in zip(self.spec.scan_axes, self.scan_points)
                          if "omega" in axis.targets), np.full(self.shape[0], base.omega))
            with np.errstate(over="ignore", divide="ignore"):
                steps = np.maximum(float(cfg.steps_per_period), np.ceil(2 * np.pi / omega / h_max - 1e-9))
        else:
            steps = np.array([float(pgtcore.effective_steps_per_period(self.params_at(k), cfg))
                              for k in range(self.shape[0])])
        too_many = ~np.isfinite(steps) | (steps > MAX_STEPS_PER_PERIOD)
        if too_many.any():
            k = int(np.argmax(too_many))
            omega_k = float(self.params_at(k).omega)
            field = (f"scan.values[{k}]" if "omega" in self.spec.scan.targets else
                     f"scan2.values[{self.slice_of(k)}]" if "omega" in self.spec.scan_targets() else "params.omega")
            if np.isfinite(steps[k]):
                lowest = omega_k * float(steps[k]) / MAX_STEPS_PER_PERIOD
            else:
                # 2 pi / omega overflowed (omega 1e-308): the bound from the step the
                # fastest natural period sets, which does not depend on omega
                h = 2 * np.pi / pgtcore.fastest_natural_frequency(self.params_at(k)) / cfg.steps_per_natural_period
                lowest = 2 * np.pi / (h * MAX_STEPS_PER_PERIOD)
            needs = f"{float(steps[k]):.3g}" if np.isfinite(steps[k]) else "more than 1.8e308 (the largest float)"
            bound = f"omega >= {lowest:.3g} here" if np.isfinite(lowest) and lowest > 0 else "a larger omega"
            raise SpecError(field, f"omega = {omega_k:g} needs {needs} RK4 steps per period; at most "
                                   f"2**53 ({MAX_STEPS_PER_PERIOD:.3g}) can be counted: {bound}")
        return steps.astype(np.int64)

    # -- layout ---------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int, int]:
        return self.spec.shape

    @property
    def chunks(self) -> tuple[int, int, int]:
        s = self.spec.store
        shape = self.shape
        return (min(s.chunk_scan, shape[0]), min(s.chunk_x, shape[1]), min(s.chunk_y, shape[2]))

    @property
    def block_grid(self) -> tuple[int, int, int]:
        return tuple(-(-n // c) for n, c in zip(self.shape, self.chunks))  # type: ignore[return-value]

    def blocks(self) -> list[tuple[int, int, int]]:
        return list(itertools.product(*(range(n) for n in self.block_grid)))  # type: ignore[arg-type]

    def block_slices(self, block: tuple[int, int, int]) -> tuple[slice, slice, slice]:
        return tuple(slice(b * c, min((b + 1) * c, n)) for b, c, n in zip(block, self.chunks, self.shape))  # type: ignore[return-value]

    def poincare_index(self) -> list[int]:
        n = self.base.n_planets
        return [state_index(name, n) for name in self.spec.store.poincare_coords]

    # -- initial states ---------------------------------------------------------------------
    @cached_property
    def initial_values(self) -> InitialValues:
        """The strategy of the study's kind of initial values (grid or samples)."""
        return initial_values(self.spec, self.base.n_planets)

    def initial_states(self, xs: slice, ys: slice) -> np.ndarray:
        """States (len(xs) * len(ys), 4N) of a tile, x-major, as the spec defines them (a
        sampled study: samples xs, drawn deterministically from (seed, index))."""
        return self.initial_values.states(xs, ys)


def parameter_table() -> list[dict]:
    """Every model parameter a spec can set: name, kind, Table 1 default and the range the
    model enforces (the message pgtcore gives for a value far outside it), its unit (D0, w_n:
    the scales of the dimensionless model; mm, K, ...) and a one-line description, for the
    API docs and GET /parameters."""
    kinds = _kinds()
    defaults = pgtcore.Params()
    rows = []
    for name, kind in kinds.items():
        if not kind:
            continue
        default = getattr(defaults, name)
        ranges = []
        if kind in ("float", "int"):
            for probe in (-1e5, 0, 1e5):
                try:
                    probed: dict[str, Any] = {name: type(default)(probe) if kind == "int" else float(probe)}
                    pgtcore.Params(**probed)
                except pgtcore.ParameterError as err:
                    if err.field == name:
                        ranges.append(err.requirement or err.message)
                except (TypeError, ValueError, OverflowError, ZeroDivisionError):
                    pass
        unit, description = units.parameter_doc(name)
        rows.append({"name": name, "kind": kind, "default": default, "unit": unit or None,
                     "description": description, "range": "; ".join(dict.fromkeys(ranges)) or None})
    return rows
