"""Model computations behind the paper-reproduction report that are not grid cells: phase
portraits of stored attractors and the linear-response argument about drive-side contact."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import pgtcore

from worker.study import Study


def params_at(spec: dict, scan_value: float) -> pgtcore.Params:
    """The model parameters of `spec` (preset and overrides applied) at one scan value."""
    return _at(Study.from_spec(spec), scan_value)


def _at(study: Study, scan_value: float) -> pgtcore.Params:
    return study.base.replace(**{t: float(scan_value) for t in study.spec.scan.targets})


def orbit_portrait(spec: dict, scan_value: float, state: np.ndarray, periods: int) -> dict:
    """Dense x_s1(t), x_s1'(t) over `periods` mesh periods from a state on a stored attractor
    (taken at a Poincare section, t = 0 mod T) and its Poincare points; the amplitude of
    x_s1 is half its peak-to-peak range over those periods."""
    study = Study.from_spec(spec)
    params = _at(study, scan_value)
    n = params.n_planets
    tr = pgtcore.trajectory(params, np.asarray(state, dtype=float)[None, :], n_periods=periods,
                            **study.spec.integration.kernel_settings())
    x, v = tr.y[:, 0], tr.y[:, n]
    return {"t": tr.t, "x_s1": x, "v_s1": v, "px": tr.poincare[:, 0], "pv": tr.poincare[:, n],
            "amplitude": 0.5 * float(np.ptp(x)) if x.size else float("nan"), "backlash": params.D1,
            "motion": int(tr.motion), "period": int(tr.period)}


@dataclass(frozen=True)
class LinearContact:
    """The response of the same train with every mesh always in contact (backlash D = 0,
    which makes the piecewise mesh force linear: k (x -+ 0) + zeta x' on both sides)."""

    static: float  # mean of x_s1 over the orbit: the dynamic mean deflection beyond the backlash
    amplitude: float  # half the peak-to-peak range of x_s1
    minimum: float  # min x_s1 over the orbit; < 0 means the drive-side-only response cannot exist
    period: int
    motion: int

    @property
    def ratio(self) -> float:
        return self.amplitude / self.static if self.static else float("inf")


def linear_contact(spec: dict, scan_value: float) -> LinearContact:
    """Can the response at `scan_value` be drive-side only? If it were, every mesh would stay
    in its drive-side regime, where the equations are those of the linear system with D = 0
    shifted by D (x = D + x_lin). That linear, time-periodic system has one periodic
    response; if its x_s1 goes below 0 anywhere, x = D + x_lin goes below D: the teeth separate,
    contradicting the assumption. So min x_lin < 0 proves separation under Eq. (18)."""
    study = Study.from_spec(spec)
    params = _at(study, scan_value).replace(D1=0.0, D2=0.0)
    settings = study.spec.integration.kernel_settings()
    y0 = pgtcore.initial_states(params, x_s=np.array([0.0]), v_s=np.array([0.0]))
    tr = pgtcore.trajectory(params, y0, n_periods=4, **settings)
    x = tr.y[:, 0]
    t = tr.t
    mean = float(np.trapezoid(x, t) / (t[-1] - t[0]))  # time mean: the dense points are not equally spaced
    return LinearContact(static=mean, amplitude=0.5 * float(np.ptp(x)), minimum=float(x.min()),
                         period=int(tr.period), motion=int(tr.motion))


def stiffness_summary(spec: dict, scan_value: float) -> dict:
    """pgtcore.stiffness_summary of the variant's model: k_sp, k_rp [N/mm per face width... see
    pgtcore], double/single ratios and the dimensionless mean k_r."""
    return pgtcore.stiffness_summary(params_at(spec, scan_value))
