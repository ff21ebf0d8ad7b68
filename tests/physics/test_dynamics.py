"""The kernel against equilibria, linear vibration theory and the paper's statements."""

import numpy as np
import pytest

import pgtcore
from pgtcore import Motion, Params

from linear import frequency_response, jacobian, static_deflection

# Constant stiffness, frictionless: the harmonic model with zero amplitude.
LINEAR = dict(stiffness="harmonic", harmonic_amplitude=0.0, mu_s=0.0, mu_r=0.0)


@pytest.mark.parametrize("ring_ratio", [1.0, 0.8])
def test_equilibrium_matches_the_static_solution(ring_ratio):
    p = Params(eps1=0.0, eps2=0.0, ring_stiffness_ratio=ring_ratio, **LINEAR)
    delta = static_deflection(p)
    # 0.039 / 0.030 for k = 1 (model notes' sanity check)
    if ring_ratio == 1.0:
        assert delta == pytest.approx([0.0389, 0.0299], abs=2e-4)
    y0 = np.vstack([
        pgtcore.initial_states(p, [1.2], [0.1], x_r=1.1),
        pgtcore.initial_states(p, [1.3], [-0.2], x_r=1.0, planets="first", x_s_others=1.05),
    ])
    r = pgtcore.evaluate(p, y0, method="fixed", n_transient=600, n_record=4)
    n = p.n_planets
    final = r.poincare[:, -1]
    # both cells, the symmetric one and planet 1 perturbed alone, reach the static solution
    assert np.allclose(final[:, :n], p.D1 + delta[0], atol=1e-9)
    assert np.allclose(final[:, 2 * n : 3 * n], p.D2 + delta[1], atol=1e-9)
    assert np.allclose(final[:, n : 2 * n], 0.0, atol=1e-9)
    assert np.all(r.motion == Motion.PERIODIC) and np.all(r.period == 1)
    assert np.all(r.dsr == 1.0)


def test_perturbing_one_planet_relaxes_to_the_symmetric_equilibrium():
    p = Params(eps1=0.0, eps2=0.0, **LINEAR)
    delta = static_deflection(p)
    y0 = pgtcore.initial_states(p, [1.3], [-0.2], x_r=1.0 + delta[1], planets="first", x_s_others=1.0 + delta[0])
    r = pgtcore.evaluate(p, y0, method="fixed", n_transient=800, n_record=4)
    n = p.n_planets
    assert np.allclose(r.poincare[0, -1, :n], p.D1 + delta[0], atol=1e-8)
    assert np.allclose(r.poincare[0, -1, 2 * n : 3 * n], p.D2 + delta[1], atol=1e-8)


@pytest.mark.parametrize("omega", [0.6, 1.05, 1.8, 2.3, 2.7, 3.6])
def test_small_excitation_matches_the_linear_frequency_response(omega):
    eps = 2e-4 if omega < 2 else 5e-5
    p = Params(omega=omega, eps1=eps, eps2=eps, **LINEAR)
    delta = static_deflection(p)
    y0 = pgtcore.initial_states(p, [1.0 + delta[0]], [0.0], x_r=1.0 + delta[1])
    r = pgtcore.evaluate(p, y0, method="fixed", n_transient=400, n_record=8, steps_per_period=256)
    amp = np.abs(frequency_response(p, omega))
    assert r.dsr[0] == 1.0  # stays in contact: the linear theory applies
    measured = 0.5 * (r.xs1_max[0] - r.xs1_min[0])
    assert measured == pytest.approx(amp[0], rel=2e-5)
    # the ring coordinate from the Poincare points' phase-independent check: mean is static
    assert r.period[0] == 1


def test_lyapunov_of_a_stable_linear_response_is_the_slowest_decay_rate():
    p = Params(eps1=0.002, eps2=0.002, **LINEAR)
    y0 = pgtcore.initial_states(p, [1.04], [0.0], x_r=1.03)
    r = pgtcore.evaluate(p, y0, method="fixed", n_transient=200, n_record=400)
    # Restrict to the invariant subspace x_s,i + x_r,i = x_s,j + x_r,j (and velocities),
    # which excludes the 2(N-1) neutral modes.
    n = p.n_planets
    constraint = np.zeros((2 * (n - 1), 4 * n))
    for i in range(n - 1):
        for offset, row in ((0, i), (n, n - 1 + i)):
            constraint[row, offset + i] = constraint[row, 2 * n + offset + i] = 1.0
            constraint[row, offset + i + 1] = constraint[row, 2 * n + offset + i + 1] = -1.0
    basis = np.linalg.svd(constraint)[2][2 * (n - 1) :].T
    eig = np.linalg.eigvals(basis.T @ jacobian(p) @ basis)
    assert r.lyapunov[0] == pytest.approx(eig.real.max(), rel=0.05)


def test_in_phase_planets_stay_bitwise_symmetric():
    p = Params(eps1=0.06, eps2=0.06)  # chaotic, with separation
    y0 = pgtcore.initial_states(p, [0.5, 2.0], [1.0, -1.5])
    r = pgtcore.evaluate(p, y0, n_transient=50, n_record=16)
    P = r.poincare
    assert np.array_equal(P[:, :, 0], P[:, :, 1]) and np.array_equal(P[:, :, 0], P[:, :, 2])
    assert np.array_equal(P[:, :, 6], P[:, :, 8])
    assert np.array_equal(r.dsr_mesh[:, 0], r.dsr_mesh[:, 2])


class TestPaperStatements:
    """Sect. 4.1.1: Table 1 at omega = 2.7."""

    cells = staticmethod(lambda p: pgtcore.initial_states(p, [1.05, 0.0, 2.0], [0.0, 0.0, -1.0]))

    def test_small_excitation_is_period_one_without_separation(self):
        p = Params(eps1=0.005, eps2=0.005)
        r = pgtcore.evaluate(p, self.cells(p))
        assert np.all(r.motion == Motion.PERIODIC) and np.all(r.period == 1)
        assert np.all(r.dsr == 1.0) and not r.separation.any() and not r.backside.any()
        assert np.all(r.xs1_min > p.D1)

    def test_larger_excitation_separates_the_teeth(self):
        p = Params(eps1=0.02, eps2=0.02)
        r = pgtcore.evaluate(p, self.cells(p))
        assert np.all(r.separation) and np.all(r.dsr < 0.95)
        assert np.all(r.n_separation > 0) and not r.backside.any()
        assert np.allclose(r.dsr + r.dir, 1.0)

    def test_chaos_and_back_side_contact_at_large_excitation(self):
        p = Params(eps1=0.16, eps2=0.16)
        r = pgtcore.evaluate(p, self.cells(p))
        assert np.all(r.motion == Motion.CHAOTIC) and np.all(r.lyapunov > 0.05)
        assert np.all(r.backside) and np.all(r.bdir > 0)
        assert np.allclose(r.dsr + r.dir, 1.0) and np.all(r.bdir <= r.dir)


@pytest.mark.parametrize("omega, eps", [(2.7, 0.005), (1.2, 0.02)])
def test_shooting_gives_the_brute_force_orbit(omega, eps):
    """The adaptive transient with shooting reaches the orbit that 2000 brute-force
    transient periods converge to, at a fraction of the periods. On the external-equivalent
    tooth model, where both orbits are stable: under the default internal model the
    symmetric period-1 orbit at omega 1.2 that symmetric brute force reaches is unstable to
    planet-asymmetric perturbations (tests/physics/test_orbits.py), and shooting rightly rejects it."""
    p = Params(omega=omega, eps1=eps, eps2=eps, ring_tooth="external-equivalent")
    y0 = pgtcore.initial_states(p, [1.05, 0.0, 2.0, 1.1], [0.0, 0.0, -1.0, 0.3])
    full = pgtcore.evaluate(p, y0, method="fixed", n_transient=2000)
    fast = pgtcore.evaluate(p, y0)
    assert (full.motion == Motion.PERIODIC).all()
    assert np.array_equal(fast.period, full.period) and np.array_equal(fast.motion, full.motion)
    assert (fast.transient_periods < 2000 / 4).all()
    for c in range(len(y0)):  # the same cycle, whatever phase the record starts in
        per = full.period[c]
        got = np.sort(fast.poincare[c, :per, 0])
        want = np.sort(full.poincare[c, :per, 0])
        np.testing.assert_allclose(got, want, atol=1e-7)
    np.testing.assert_allclose(fast.dsr, full.dsr, atol=1e-6)
    assert (fast.residual <= 1e-10).all() and (fast.spectral_radius < 1).all()


def test_divergence_is_labelled_and_isolated():
    # Zero backlash and damping: a Mathieu equation at its principal parametric resonance
    # (omega = 2 w_1), whose response grows exponentially from any perturbation.
    base = dict(stiffness="harmonic", harmonic_amplitude=0.3, mu_s=0.0, mu_r=0.0, eps1=0.0, eps2=0.0,
                F1=0.0, F2=0.0, D1=0.0, D2=0.0, omega=2 * 1.0698)
    unstable = Params(zeta_s=0.0, zeta_r=0.0, **base)
    damped = Params(zeta_s=0.3, zeta_r=0.3, **base)
    y0 = pgtcore.initial_states(unstable, [0.1, 0.0], [0.0, 0.0])
    r = pgtcore.evaluate(unstable, y0, n_transient=300, n_record=8)
    assert r.motion[0] == Motion.UNBOUNDED and r.transient_periods[0] < 300
    assert np.isnan(r.dsr[0]) and np.isnan(r.poincare[0]).all() and np.isnan(r.lyapunov[0])
    # the rest state stays at rest, exactly on an orbit that shooting finds unstable: no attractor
    assert np.all(r.poincare[1] == 0.0)
    assert r.motion[1] == Motion.UNDETERMINED and r.reason[1] == pgtcore.Reason.UNSTABLE_ONLY
    ok = pgtcore.evaluate(damped, y0, n_transient=300, n_record=8)
    assert np.all(ok.motion == Motion.PERIODIC) and np.isfinite(ok.poincare).all()


def test_trajectory_is_consistent_with_evaluate():
    # the period-3 orbit of the external-equivalent model (chaotic under the default one)
    p = Params(eps1=0.02, eps2=0.02, ring_tooth="external-equivalent")
    y0 = pgtcore.initial_states(p, [1.05], [0.0])
    tr = pgtcore.trajectory(p, y0, n_periods=6)
    r = pgtcore.evaluate(p, y0, parallel=False)
    assert r.period[0] == 3  # the period-3 orbit with separation: the portrait runs on it
    T = 2 * np.pi / p.omega
    assert np.all(np.diff(tr.t) > 0)
    at_sections = np.isclose(np.mod(tr.t / T + 1e-9, 1.0), 0.0, atol=1e-8)
    assert np.allclose(tr.y[at_sections][-6:], tr.poincare, atol=1e-12)
    # the dense window lies on the converged orbit: its section points are the orbit's
    assert np.allclose(np.sort(tr.poincare[:3, 0]), np.sort(r.poincare[0, :3, 0]), atol=1e-8)
    assert tr.y[:, 0].min() == pytest.approx(r.xs1_min[0], abs=1e-4)
