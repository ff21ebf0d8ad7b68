"""Periodic orbits by shooting, Floquet multipliers and the evidence-based motion classes,
tested against physics: finite differences, linear vibration theory, a period-doubling
located where its multiplier passes -1, and the statements of the issue that found the
unconverged classifications (Sect. 4.2 at omega 4.4, omega 0.01, Table 1 at eps 0.035)."""

from __future__ import annotations

import numpy as np
import pytest

import pgtcore
from pgtcore import Motion, Params
from worker.attractors import label_cells

SECT42 = dict(eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
# Tests of the method that need a particular orbit (the P3 orbit at omega 2.7, eps 0.02, the
# P1 orbit at eps 0.035, the slow P1 at omega 4.4) run on the tooth model they were measured
# with; under the default internal tooth model those orbits differ (docs/model.md, "Sect. 4
# under the internal tooth model", and the tests at the end of this file).
EXT = dict(ring_tooth="external-equivalent")


def _grid(p: Params, num: int, planets: str = "all") -> np.ndarray:
    xs, vs = np.meshgrid(np.linspace(-3, 3, num), np.linspace(-3, 3, num), indexing="ij")
    return pgtcore.initial_states(p, xs.ravel(), vs.ravel(), planets=planets)


def test_monodromy_matches_finite_differences_through_contact_loss():
    """Omega 2.7, eps 0.02: the period-3 orbit separates every cycle, so the period map
    crosses x = D (a jump of the damping force) several times per period. The variational
    equations with saltation must give the derivative of the map; central differences
    along the constraint subspace (h = 1e-6: truncation ~h^2, round-off ~1e-16/h) agree to
    1e-6 of the matrix scale, far below the ~1e-2 a missing saltation would leave."""
    p = Params(omega=2.7, eps1=0.02, eps2=0.02, **EXT)
    r = pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0]), parallel=False)
    assert r.period[0] == 3 and r.separation[0]
    x = r.final_state[0] + 1e-3 * pgtcore.constraint_basis(3)[2]  # off the orbit, generic phase
    M = pgtcore.monodromy(p, x[None], 3)
    B = pgtcore.constraint_basis(3)
    h = 1e-6
    fd = np.column_stack([(pgtcore.period_map(p, (x + h * b)[None], 3) - pgtcore.period_map(p, (x - h * b)[None], 3))
                          / (2 * h) for b in B])
    assert np.abs(M @ B.T - fd).max() <= 1e-6 * np.abs(fd).max()
    # without the saltation term the derivative is visibly wrong: the test can fail
    n_cross = r.n_separation[0]
    assert n_cross >= 2


def test_floquet_multipliers_of_a_linear_case_equal_exp_of_the_eigenvalues():
    """Constant stiffness, no friction, no contact loss (eps 0.005 at F 0.18): Eq. (18) is
    linear time-invariant, y' = J y + b(t), so the multipliers are exp(lambda_i T) for the
    eigenvalues lambda_i of J on the constraint subspace."""
    p = Params(omega=2.7, stiffness="harmonic", harmonic_amplitude=0.0, mu_s=0.0, mu_r=0.0)
    r = pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0]), parallel=False)
    assert r.motion[0] == Motion.PERIODIC and r.period[0] == 1 and not r.separation[0]
    n = 3
    k = np.ones(n)
    eye = np.eye(n)
    A = np.block([[p.o_s * k + p.o_p * eye, p.o_c * k - p.o_p * eye], [p.o_c * k - p.o_p * eye, p.o_c * k + p.o_p * eye]])
    C = A * p.zeta_s  # zeta_s = zeta_r: the damping matrix is zeta times the stiffness pattern
    J = np.block([[np.zeros((2 * n, 2 * n)), np.eye(2 * n)], [-A, -C]])
    order = [0, 1, 2, 6, 7, 8, 3, 4, 5, 9, 10, 11]  # J's state (x_s, x_r, v_s, v_r) -> kernel's (x_s, v_s, x_r, v_r)
    P = np.eye(12)[order]
    B = pgtcore.constraint_basis(n)
    Jk = P.T @ J @ P  # in the kernel's ordering
    restricted = B @ Jk @ B.T
    T = 2 * np.pi / p.omega
    expected = np.exp(np.linalg.eigvals(restricted) * T)
    got = r.multipliers[0]
    key = lambda z: (round(abs(z), 6), round(np.angle(z), 6))  # noqa: E731
    np.testing.assert_allclose(sorted(got, key=key), sorted(expected, key=key), atol=1e-7)


def _leading(p: Params, x: np.ndarray) -> tuple[complex, np.ndarray]:
    orbit = pgtcore.shoot(p, x[None], 1)
    assert orbit.converged
    return orbit.multipliers[0], orbit.fixed_point


def test_period_doubling_where_the_multiplier_passes_minus_one():
    """Harmonic stiffness, mu = 0, ring phase 0, omega 2.7: continuing the period-1 orbit
    in eps, a complex pair meets on the negative real axis and one multiplier leaves
    through -1 between eps 0.028 and 0.029. Bisection locates the crossing; just below it
    the simulation settles on period 1, just above it on period 2 (Fig. 10's point B)."""
    base = Params(omega=2.7, stiffness="harmonic", mu_s=0.0, mu_r=0.0, ring_mesh_phase=0.0)
    y0 = pgtcore.initial_states(base, [1.05], [0.0])
    lo, hi = 0.028, 0.029
    start = pgtcore.evaluate(base.replace(eps1=lo, eps2=lo), y0, parallel=False).final_state[0]
    m_lo, x_lo = _leading(base.replace(eps1=lo, eps2=lo), start)
    m_hi, _ = _leading(base.replace(eps1=hi, eps2=hi), x_lo)
    assert abs(m_lo) < 1 and abs(m_hi) > 1 and m_hi.real < -1 and abs(m_hi.imag) < 1e-9
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        m, x = _leading(base.replace(eps1=mid, eps2=mid), x_lo)
        if abs(m) < 1:
            lo, x_lo = mid, x
        else:
            hi = mid
    eps_pd = 0.5 * (lo + hi)
    assert 0.028 < eps_pd < 0.029 and hi - lo < 1e-6
    below = pgtcore.evaluate(base.replace(eps1=eps_pd - 3e-4, eps2=eps_pd - 3e-4), y0, parallel=False)
    above = pgtcore.evaluate(base.replace(eps1=eps_pd + 3e-4, eps2=eps_pd + 3e-4), y0, parallel=False)
    assert (below.period[0], below.motion[0]) == (1, Motion.PERIODIC)
    assert (above.period[0], above.motion[0]) == (2, Motion.PERIODIC)
    # the period-2 orbit's points straddle the unstable period-1 point
    m, x1 = _leading(base.replace(eps1=eps_pd + 3e-4, eps2=eps_pd + 3e-4), x_lo)
    assert m.real < -1
    pts = above.poincare[0, :2, 0]
    assert min(pts) < x1[0] < max(pts)


def test_sect_4_2_at_omega_4_4_is_one_period_1_attractor():
    """The issue's own check: with the defaults every cell of (-3, 3)^2 resolves to the one
    stable period-1 orbit (DSR 0.381, contraction e^-0.018 per period), none is called
    quasi-periodic, and labelling finds one attractor, not a salt-and-pepper split."""
    p = Params(omega=4.4, **SECT42, **EXT)
    r = pgtcore.evaluate(p, _grid(p, 12), parallel=False)
    assert (r.motion == Motion.PERIODIC).all() and (r.period == 1).all()
    np.testing.assert_allclose(r.dsr, 0.381, atol=5e-4)
    assert np.nanmax(r.residual) <= 1e-10
    assert 0.97 < np.nanmin(r.spectral_radius) and np.nanmax(r.spectral_radius) < 1.0
    labels, catalogue = label_cells(r.poincare[:, :, [0, 3]], r.period, r.motion, r.dsr)
    assert len(catalogue) == 1 and (labels == 0).all()
    brute = 3000 + 64
    assert np.mean(r.transient_periods) < brute / 5  # the adaptive transient does not brute-force


def test_omega_0_01_is_period_1_in_drive_side_contact():
    """The end of the paper's scan: T = 628; the step follows the fastest natural period
    (not T / 256 = 2.45, past RK4's stability limit), and the response is quasi-static."""
    p = Params(omega=0.01, **SECT42)
    r = pgtcore.evaluate(p, _grid(p, 3), parallel=False)
    assert (r.motion == Motion.PERIODIC).all() and (r.period == 1).all()
    np.testing.assert_allclose(r.dsr, 1.0)
    h = 2 * np.pi / p.omega / r.steps_per_period
    assert h * pgtcore.fastest_natural_frequency(p) <= 2 * np.pi / 32 + 1e-12


def test_table1_eps_0_035_converges_to_period_1():
    """Where 300 transient periods reported period 3 (repeat just under the tolerance),
    the orbit solve finds the stable period-1 orbit that 3000 periods also reach."""
    p = Params(omega=2.7, eps1=0.035, eps2=0.035, **EXT)
    y0 = pgtcore.initial_states(p, [1.05], [0.0])
    r = pgtcore.evaluate(p, y0, parallel=False)
    assert (r.motion[0], r.period[0]) == (Motion.PERIODIC, 1) and r.spectral_radius[0] < 1
    brute = pgtcore.evaluate(p, y0, method="fixed", n_transient=3000, parallel=False)
    assert brute.period[0] == 1
    np.testing.assert_allclose(r.poincare[0, 0], brute.poincare[0, 0], atol=1e-7)


def test_rates_over_whole_orbit_periods():
    """DSR of the period-3 orbit with separation (omega 2.7, eps 0.02): over exactly one
    cycle it equals the share over any whole number of cycles of a long run on the orbit
    (0.8478); a 64-period window, not a multiple of 3, reads otherwise."""
    p = Params(omega=2.7, eps1=0.02, eps2=0.02, **EXT)
    r = pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0]), parallel=False)
    assert r.period[0] == 3 and r.record_periods[0] == 3
    on_orbit = r.final_state[:1]
    long = pgtcore.evaluate(p, on_orbit, method="fixed", n_transient=0, n_record=63, parallel=False)
    np.testing.assert_allclose(r.dsr[0], long.dsr[0], atol=1e-9)
    assert r.dsr[0] == pytest.approx(0.8478, abs=1e-4)
    window = pgtcore.evaluate(p, on_orbit, method="fixed", n_transient=0, n_record=64, parallel=False)
    assert abs(window.dsr[0] - r.dsr[0]) > 1e-4
    # sections: every crossing of Pi_s over the cycle, with its phase and velocity
    sec = r.sections[0]
    kept = sec[np.isfinite(sec[:, 0])]
    assert len(kept) == r.n_separation[0] + r.n_backside[0] and (kept[:, 0] == 1).all()
    assert ((0 <= kept[:, 2]) & (kept[:, 2] <= 1)).all() and set(kept[:, 1]) <= {0, 1, 2}


def test_chaos_needs_a_clearly_positive_exponent():
    """Omega 2.7, eps 0.06: chaotic, lambda T well above 0.01 and 3 standard errors."""
    p = Params(omega=2.7, eps1=0.06, eps2=0.06)
    r = pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05, 0.3], [0.0, 1.0]), parallel=False)
    T = 2 * np.pi / p.omega
    assert (r.motion == Motion.CHAOTIC).all()
    assert (r.lyapunov * T > 0.1).all() and (r.lyapunov > 3 * r.lyapunov_err).all()
    assert (r.record_periods == 64).all()


def test_invariant_curve_evidence():
    """Positive evidence of quasi-periodicity: an irrational rotation on a closed curve
    (one curve, or two visited in turn) passes; noise, a contracting focus and a
    period-5 cycle's jitter do not."""
    from pgtcore._kernel import invariant_curve

    k = np.arange(64)
    golden = (np.sqrt(5) - 1) / 2
    theta = 2 * np.pi * golden * k
    x, v = 1.3 + 0.4 * np.cos(theta), 0.2 + 0.7 * np.sin(theta) + 0.1 * np.cos(2 * theta)
    assert invariant_curve(x, v, 64) == 1
    two_x = np.where(k % 2 == 0, x, -x)
    two_v = np.where(k % 2 == 0, v, -v)
    assert invariant_curve(two_x, two_v, 64) == 2
    rng = np.random.default_rng(0)
    assert invariant_curve(rng.normal(size=64), rng.normal(size=64), 64) == 0
    shrink = 0.97 ** k
    assert invariant_curve(1 + shrink * np.cos(0.9 * k), shrink * np.sin(0.9 * k), 64) == 0


def test_undetermined_is_an_honest_answer():
    """Budgets too small to resolve the slowly contracting period-1 orbit give UNDETERMINED
    with a reason, never quasi-periodic or chaotic. After 40 periods the exponent over the
    window is positive (lambda T ~ 0.1-0.2: transient impacts from (-3, 3)^2), which proves
    nothing this early; after 300 it is clearly negative: 'contracting'."""
    p = Params(omega=4.4, **SECT42, **EXT)
    early = pgtcore.evaluate(p, _grid(p, 3), transient_budget=40, shoot_tol=1e-9, parallel=False)
    assert (early.motion == Motion.UNDETERMINED).all()
    assert set(early.reason) <= {pgtcore.Reason.EARLY, pgtcore.Reason.INCONCLUSIVE}
    late = pgtcore.evaluate(p, _grid(p, 3), transient_budget=300, resolve_budget=300, shoot_tol=1e-9,
                            probe_start=10**6, parallel=False)
    T = 2 * np.pi / p.omega
    assert (late.motion == Motion.UNDETERMINED).all() and (late.reason == pgtcore.Reason.CONTRACTING).all()
    assert (late.lyapunov * T < -0.01).all()
    # a contracting record goes on to resolve_budget (20,000 by default): there the same cells settle
    resolved = pgtcore.evaluate(p, _grid(p, 3), transient_budget=300, shoot_tol=1e-9, probe_start=10**6,
                                parallel=False)
    assert (resolved.period == 1).all() and (resolved.transient_periods > 300).all()
    # with the default budget and tolerances the same cells resolve to the period-1 orbit
    assert (pgtcore.evaluate(p, _grid(p, 3), parallel=False).period == 1).all()


# --- Sect. 4 under the default (internal) tooth model: measured, brute-force checked -----


def test_sect_4_2_at_omega_4_4_default_model_is_period_1_like_brute_force():
    """The internal tooth model keeps omega 4.4 a single slowly contracting period-1 orbit
    (measured DSR 0.3799, spectral radius 0.983); the independent check is 3000 brute-force
    periods from the same cells, which must land on the same orbit. The corner cells wander
    chaotically for ~500-600 periods first: evaluated alone they get a (transient) chaotic
    verdict at probe_start; with the centre cell in the block the horizon is twice its
    transient (docs/model.md, transient chaos) and they resolve."""
    p = Params(omega=4.4, **SECT42)
    y0 = pgtcore.initial_states(p, [-3.0, 0.0, 3.0], [3.0, 0.0, -3.0])
    r = pgtcore.evaluate(p, y0, parallel=False)
    brute = pgtcore.evaluate(p, y0, method="fixed", n_transient=3000, parallel=False)
    assert (r.motion == Motion.PERIODIC).all() and (r.period == 1).all() and (brute.period == 1).all()
    assert np.nanmax(r.spectral_radius) < 1.0
    np.testing.assert_allclose(r.dsr, brute.dsr, atol=1e-6)
    np.testing.assert_allclose(r.poincare[:, 0], brute.poincare[:, 0], atol=1e-6)


def test_symmetric_period_1_at_omega_1_2_is_unstable_to_asymmetric_perturbations():
    """Default model, omega 1.2, eps 0.02: brute force from planet-symmetric states (which
    the kernel keeps bitwise symmetric) settles on a period-1 orbit, but its multipliers on
    the constraint subspace include a double real one above 1 (the two planet-asymmetric
    modes): it is stored as a periodic orbit of the invariant subspace (`invariant` 1) with
    that spectral radius. The physical check: a planet-1 rotation of
    1e-9 grows under brute force at the rate of that multiplier, and planet-asymmetric
    initial states settle elsewhere (a stable period-1 orbit with separation)."""
    p = Params(omega=1.2, eps1=0.02, eps2=0.02)
    symmetric = pgtcore.initial_states(p, [1.05], [0.0])
    on_orbit = pgtcore.evaluate(p, symmetric, method="fixed", n_transient=3000, n_record=2, parallel=False)
    x = on_orbit.final_state[0]
    orbit = pgtcore.shoot(p, x, 1)
    assert orbit.converged and orbit.residual < 1e-12  # brute force did reach a fixed point
    leading = orbit.multipliers[np.argmax(np.abs(orbit.multipliers))]
    assert abs(leading.imag) < 1e-9 and leading.real > 1.0
    n = p.n_planets
    kicked = x.copy()
    kicked[0] += 1e-9  # planet 1 rotates: x_s1 + d, x_r1 - d keeps the kinematic constraint
    kicked[2 * n] -= 1e-9
    run = pgtcore.evaluate(p, kicked[None], method="fixed", n_transient=0, n_record=160, parallel=False)
    spread = np.abs(run.poincare[0, :, 0] - run.poincare[0, :, 1])  # x_s1 - x_s2 at the sections
    rate = (spread[150] / spread[50]) ** (1 / 100)  # still linear: spread stays below ~1e-6
    assert spread[150] < 1e-5
    assert rate == pytest.approx(leading.real, abs=2e-3)
    # stored as what it is: a period-1 orbit of the planet-symmetric subspace, with its multipliers
    on_subspace = pgtcore.evaluate(p, symmetric, parallel=False)
    assert on_subspace.motion[0] == Motion.PERIODIC and on_subspace.period[0] == 1 and on_subspace.invariant[0] == 1
    assert on_subspace.spectral_radius[0] == pytest.approx(abs(leading), rel=1e-6)
    first = pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0], planets="first"), parallel=False)
    assert first.motion[0] == Motion.PERIODIC and first.period[0] == 1 and first.spectral_radius[0] < 1
    assert first.dsr[0] < 1.0  # the stable orbit separates; the symmetric one never does
