"""Continuation of periodic orbits tested against physics and against brute force: the
period doubling of the harmonic model where its multiplier passes -1 (bisection with an
independent Newton solve), the doubled branch switched onto and stable beyond it, the
softening primary resonance of a gear pair with backlash (Kahraman & Singh, J. Sound Vib.
1990: two folds, an unstable middle branch, and the jumps of a brute-force sweep up and
down at the folds), a grazing located where the orbit's extremum reaches D1 on a dense
trajectory, and stable continued points equal to brute-force orbits."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pgtcore
from pgtcore import Params
from pgtcore.continuation import continue_orbit, switch_period_doubling
from pgtcore.errors import FieldError

# Fig. 10's variant: harmonic stiffness, no friction, ring mesh in phase (omega 2.7)
HARMONIC = Params(omega=2.7, stiffness="harmonic", mu_s=0.0, mu_r=0.0, ring_mesh_phase=0.0, eps1=0.02, eps2=0.02)
# One planet, constant mesh stiffness: two meshes with backlash under a transmission error,
# the system of Kahraman & Singh (1990) whose primary resonance softens where contact is lost
BACKLASH = Params(n_planets=1, stiffness="harmonic", harmonic_amplitude=0.0, mu_s=0.0, mu_r=0.0, eps1=0.02,
                  eps2=0.02, omega=0.9)


def _settled(p: Params, x: np.ndarray, periods: int) -> np.ndarray:
    """Brute force: the stroboscopic map iterated from x (no Newton, no continuation)."""
    return pgtcore.stroboscopic(p, x[None], periods)


def _on_period_1(p: Params) -> np.ndarray:
    return _settled(p, pgtcore.initial_states(p, [1.1], [0.0])[0], 400)[-1]


HARMONIC_TOLD: list[tuple[int, float]] = []  # what the harmonic branch told as its points came (on_point)


@pytest.fixture(scope="module")
def harmonic_branch() -> pgtcore.continuation.Branch:
    return continue_orbit(HARMONIC, _on_period_1(HARMONIC), 1, "eps", (0.0, 0.04), ds=0.002, ds_max=0.01,
                          on_point=lambda points, value: HARMONIC_TOLD.append((points, value)))


def test_every_point_a_branch_accepts_is_told_as_it_comes(harmonic_branch):
    """Progress within one branch (the campaign shows it while a long branch runs): after the
    first point, each accepted point once, in order, with its parameter value."""
    assert [n for n, _ in HARMONIC_TOLD] == list(range(2, len(harmonic_branch) + 1))
    assert [v for _, v in HARMONIC_TOLD] == list(harmonic_branch.values[1:])


@pytest.fixture(scope="module")
def backlash_branch() -> pgtcore.continuation.Branch:
    return continue_orbit(BACKLASH, _on_period_1(BACKLASH), 1, "omega", (0.8, 1.6), ds=0.01, ds_max=0.05)


def _leading(p: Params, x: np.ndarray) -> tuple[float, np.ndarray]:
    orbit = pgtcore.shoot(p, x[None], 1)
    assert orbit.converged
    return float(np.abs(orbit.multipliers).max()), orbit.fixed_point


def test_period_doubling_located_where_bisection_puts_it(harmonic_branch):
    """The located period doubling equals a bisection on |mu| < 1 with pgtcore.shoot (an
    independent Newton at fixed eps) to 1e-6 in eps; its critical multiplier is -1 to the
    accuracy the 1e-7 arclength bracket allows (d mu / ds ~ 20 here)."""
    pds = [b for b in harmonic_branch.bifurcations if b.kind == "period-doubling"]
    assert len(pds) == 1
    pd = pds[0]
    assert pd.tolerance <= 1e-7 and pd.evidence["residual"] <= 1e-10
    mu = complex(*pd.evidence["multiplier"])
    assert abs(mu + 1) < 1e-5 and abs(mu.imag) < 1e-9
    lo, hi = 0.028, 0.029
    _, x_lo = _leading(HARMONIC.replace(eps1=lo, eps2=lo), pd.state)
    for _ in range(22):
        mid = 0.5 * (lo + hi)
        rho, x = _leading(HARMONIC.replace(eps1=mid, eps2=mid), x_lo)
        if rho < 1:
            lo, x_lo = mid, x
        else:
            hi = mid
    assert abs(pd.value - 0.5 * (lo + hi)) < 1e-6
    # the branch is stable before it and unstable after it (in eps), nothing else changes
    before = harmonic_branch.values < pd.value
    assert harmonic_branch.stable[before].all() and not harmonic_branch.stable[~before].any()


def test_doubled_branch_switched_onto_and_stable_beyond(harmonic_branch):
    """From the period doubling the period-2 branch starts (amplitude 1e-2 along the
    eigenvector of -1) and is stable just beyond it; at eps_PD + 3e-4 brute force from the
    paper's initial state settles on the same period-2 orbit (to 1e-8), and its two points
    straddle the now unstable period-1 point."""
    pd = next(b for b in harmonic_branch.bifurcations if b.kind == "period-doubling")
    told: list[tuple[int, float]] = []
    doubled = switch_period_doubling(HARMONIC, pd, "eps", (0.0, 0.04), ds=0.002, ds_max=0.01, max_points=12,
                                     on_point=lambda n, v: told.append((n, v)))
    assert doubled.period == 2 and len(doubled) >= 5
    assert told == [(n + 1, v) for n, v in enumerate(doubled.values) if n]  # its points as they came
    assert (doubled.residual <= 1e-10).all()
    assert abs(doubled.values[0] - pd.value) < 1e-4 and (doubled.values[:5] >= pd.value).all()
    assert doubled.stable[:5].all()
    eps = pd.value + 3e-4
    p = HARMONIC.replace(eps1=eps, eps2=eps)
    brute = _settled(p, pgtcore.initial_states(p, [1.05], [0.0])[0], 2000)[-2:]  # even: same phase
    k = int(np.argmin(np.abs(doubled.values - eps) + 10 * (np.arange(len(doubled)) > 8)))
    # the continued point nearest eps, corrected to eps exactly by an independent Newton
    orbit = pgtcore.shoot(p, doubled.states[k][None], 2)
    assert orbit.converged and orbit.stable
    d = min(np.abs(brute[-1] - orbit.cycle[j]).max() for j in range(2))
    assert d < 1e-8
    _, x1 = _leading(p, pd.state)
    pts = orbit.cycle[:, 0]
    assert min(pts) < x1[0] < max(pts)


def test_softening_resonance_has_two_folds_and_an_unstable_middle(backlash_branch):
    """Kahraman & Singh: contact loss softens the primary resonance, the response curve
    leans to lower frequency and turns twice. The continued branch turns at two folds
    (a real multiplier through +1 where omega turns), the part between them is unstable
    with a real multiplier > 1, and the other parts are stable."""
    br = backlash_branch
    folds = sorted(b.value for b in br.bifurcations if b.kind == "fold")
    assert len(folds) == 2
    low, high = folds
    assert 1.0 < low < high < 1.3
    for b in br.bifurcations:
        if b.kind == "fold":
            assert abs(complex(*b.evidence["multiplier"]) - 1) < 1e-5
            assert b.evidence["dlam_left"] * b.evidence["dlam_right"] < 0
    turn = np.nonzero(np.diff(np.sign(np.diff(br.values))))[0]
    assert len(turn) == 2
    middle = slice(turn[0] + 2, turn[1])
    assert not br.stable[middle].any()
    lead = br.multipliers[middle, 0]
    assert (np.abs(lead.imag) < 1e-9).all() and (lead.real > 1).all()
    assert br.stable[: turn[0]].all() and br.stable[turn[1] + 2:].all()


def test_sweep_up_and_down_jump_at_the_folds(backlash_branch):
    """Brute force from the previous state, omega up and then down in steps of 0.005: the
    jump up (sweep up) lies within one step of the upper fold, the jump down (sweep down)
    within one step of the lower one."""
    folds = sorted(b.value for b in backlash_branch.bifurcations if b.kind == "fold")
    step = 0.005
    omegas = np.round(np.arange(0.98, 1.26 + step / 2, step), 10)

    def sweep(values: np.ndarray) -> np.ndarray:
        x = _on_period_1(BACKLASH.replace(omega=float(values[0])))
        amplitude = []
        for w in values:
            pts = _settled(BACKLASH.replace(omega=float(w)), x, 300)
            x = pts[-1]
            t, y = pgtcore.dense_series(BACKLASH.replace(omega=float(w)), x[None], 1)
            amplitude.append(np.ptp(y[:, 0]))
        return np.array(amplitude)

    up = sweep(omegas)
    down = sweep(omegas[::-1])[::-1]
    jump_up = int(np.argmax(np.diff(up)))  # largest increase between omegas[j] and omegas[j + 1]
    jump_down = int(np.argmax(np.diff(down)))
    assert np.diff(up)[jump_up] > 0.1 and np.diff(down)[jump_down] > 0.1
    assert omegas[jump_up] <= folds[1] <= omegas[jump_up + 1]
    assert omegas[jump_down] <= folds[0] <= omegas[jump_down + 1]


def test_grazing_where_the_dense_orbit_touches_d1(backlash_branch):
    """The onset of contact loss on the sun mesh: the located grazing's orbit, integrated
    independently on a 16 times finer grid (dense samples 16 times closer), has
    min x_s1 = D1 to 1e-6; 1e-3 before it in omega the orbit stays in contact, 1e-3
    beyond it it separates."""
    folds = [b.value for b in backlash_branch.bifurcations if b.kind == "fold"]
    grazes = [b for b in backlash_branch.bifurcations if b.kind == "grazing" and b.evidence["mesh"] == 0]
    g = max(grazes, key=lambda b: min(abs(b.value - f) for f in folds))  # one away from the folds
    assert min(abs(g.value - f) for f in folds) > 1e-2
    assert g.evidence["level"] == 1 and g.evidence["extremum_distance"] < 1e-5
    p = BACKLASH.replace(omega=g.value)
    _, y = pgtcore.dense_series(p, g.state[None], 1, steps_per_period=4096)
    assert abs(y[:, 0].min() - p.D1) < 1e-6
    i = g.between[0]
    direction = np.sign(backlash_branch.values[i + 1] - backlash_branch.values[i])
    for delta, crossings in ((-1e-3, g.evidence["crossings_left"]), (1e-3, g.evidence["crossings_right"])):
        q = BACKLASH.replace(omega=g.value + direction * delta)
        orbit = pgtcore.shoot(q, g.state[None], 1)
        assert orbit.converged
        _, yq = pgtcore.dense_series(q, orbit.fixed_point[None], 1, steps_per_period=4096)
        assert (yq[:, 0].min() < q.D1) == (crossings > 0)


@pytest.mark.parametrize("name", ["harmonic", "backlash"])
def test_stable_continued_points_equal_brute_force_orbits(name, harmonic_branch, backlash_branch):
    """Every stable point (every 4th on the long branch) with spectral radius rho < 0.99:
    the stroboscopic map iterated from it, displaced by 1e-4, returns to it to 1e-8 (after
    enough periods for rho^k to shrink the displacement to 1e-13)."""
    br, base = (harmonic_branch, HARMONIC) if name == "harmonic" else (backlash_branch, BACKLASH)
    checked = 0
    for k in range(0, len(br), 1 if len(br) < 20 else 4):
        rho = br.spectral_radius[k]
        if rho >= 0.99:
            continue
        p = base.replace(**{t: float(br.values[k]) for t in br.parameter})
        periods = min(4000, int(math.ceil(math.log(1e-9) / math.log(rho))) + 10)
        x = br.states[k] + 1e-4 * pgtcore.constraint_basis(p.n_planets)[0]
        settled = _settled(p, x, periods)[-1]
        assert np.abs(settled - br.states[k]).max() < 1e-8, (k, br.values[k])
        checked += 1
    assert checked >= 4


def test_parameter_derivative_matches_the_branch(backlash_branch):
    """The tangent (from G_lam by central differences and the monodromy) predicts dz/domega;
    two independent Newton solves at omega +- 1e-4 give it by a central difference. They
    agree to 1e-4 relative (the difference's truncation is ~1e-8)."""
    br = backlash_branch
    k = 2
    t = br.tangents[k]
    predicted = t[:-1] / t[-1]
    B = pgtcore.constraint_basis(1)
    w, h = float(br.values[k]), 1e-4
    up = pgtcore.shoot(BACKLASH.replace(omega=w + h), br.states[k][None], 1).fixed_point
    down = pgtcore.shoot(BACKLASH.replace(omega=w - h), br.states[k][None], 1).fixed_point
    measured = B @ (up - down) / (2 * h)
    assert np.abs(predicted - measured).max() < 1e-4 * np.abs(measured).max()


def test_bad_input_names_the_field():
    x = _on_period_1(HARMONIC)
    for kwargs, field in ((dict(parameter="z_sun"), "parameter"), (dict(bounds=(0.03, 0.04)), "bounds"),
                          (dict(period=0), "period"), (dict(ds=0.0), "ds"), (dict(direction=2), "direction")):
        args = dict(parameter="eps", bounds=(0.0, 0.04), period=1) | kwargs
        with pytest.raises(FieldError) as err:
            continue_orbit(HARMONIC, x, args.pop("period"), args.pop("parameter"), args.pop("bounds"), **args)
        assert err.value.field == field


def test_fold_curve_passes_through_the_folds_at_another_eps(backlash_branch):
    """The fold curve in (omega, eps) from the upper fold at eps 0.02: on it a multiplier is
    +1 (to 1e-6), and at eps 0.026 (a point of the curve) a one-parameter branch in omega at
    that fixed eps, continued independently, locates a fold at the curve's omega (to 1e-6)."""
    from pgtcore.continuation import continue_curve

    fold = max((b for b in backlash_branch.bifurcations if b.kind == "fold"), key=lambda b: b.value)
    told: list[tuple[int, float]] = []
    curve = continue_curve(BACKLASH, fold, "omega", "eps", (0.8, 1.6), (0.015, 0.026), ds=0.005, max_points=12,
                           on_point=lambda n, v: told.append((n, v)))
    assert len(curve) >= 6 and (curve.residual <= 1e-10).all()
    # both halves' points as they came, counted on from the first half's: the curve's length at the end
    assert [n for n, _ in told] == list(range(2, len(curve) + 1))
    assert sorted(v for _, v in told) == sorted(curve.values[np.arange(len(curve)) != curve.start, 0])
    assert (np.abs(curve.multipliers - 1).min(axis=1) < 1e-6).all()
    end = int(np.argmax(curve.values[:, 1]))
    omega_c, eps_c = curve.values[end]
    p = BACKLASH.replace(eps1=float(eps_c), eps2=float(eps_c), omega=float(omega_c) - 0.02)
    orbit = pgtcore.shoot(p, curve.states[end][None], 1)
    assert orbit.converged
    branch = continue_orbit(p, orbit.fixed_point, 1, "omega", (omega_c - 0.05, omega_c + 0.05), ds=0.005,
                            ds_max=0.01, contacts=False, max_points=60)
    folds = [b.value for b in branch.bifurcations if b.kind == "fold"]
    assert folds and min(abs(f - omega_c) for f in folds) < 1e-6
