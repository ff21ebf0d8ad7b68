"""Planet-symmetric orbits that are unstable to planet-asymmetric perturbations.

With every planet alike and the meshes in phase (Table 1: 27/3 and 123/3 are integers),
the states with all planets equal form an invariant subspace: a trajectory started there
never leaves it (the kernel keeps it bitwise symmetric). An orbit can be stable within it
and unstable across it. Measured in Sect. 4.2 (eps 0.14, F 0.1) at omega 1.4: a period-2
orbit, the paper's q2, with transverse multipliers 1.75 (double: the two asymmetric planet
modes). Such a cell must not be called chaotic because its tangent grows: it is stored as
what it is, a period-2 orbit on the invariant subspace (`invariant` 1), stable within it,
with its multipliers in the whole space (the transverse 1.75 says that any asymmetry leaves
it); `subspace="symmetric"` judges it among symmetric states only, where it is a stable
period-2 attractor."""

import numpy as np
import pgtcore
import pytest

P = pgtcore.Params(omega=1.4, eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)
# the orbit's Poincare point to 8 digits (Newton polishes it)
GUESS = np.repeat([1.812744, -1.5713222, -0.22722327, -1.64935248], 3)[None, :]


@pytest.fixture(scope="module")
def orbit():
    o = pgtcore.shoot(P, GUESS, 2, subspace="symmetric")
    assert o.converged and o.residual <= 1e-10
    return o


def test_stable_among_symmetric_states_unstable_across_them(orbit):
    full = pgtcore.shoot(P, orbit.fixed_point[None, :], 2)
    assert full.converged
    sym = np.sort_complex(orbit.multipliers)
    assert len(orbit.multipliers) == 4 and orbit.spectral_radius < 1.0
    # the constraint-space spectrum contains the symmetric one, plus the transverse pair
    for m in sym:
        assert np.abs(full.multipliers - m).min() <= 1e-7 * max(1.0, abs(m))
    transverse = [m for m in full.multipliers if np.abs(sym - m).min() > 1e-6]
    assert len(transverse) == 4  # 2N + 2 - 4 = 4 for N = 3: two asymmetric modes, x and v
    assert full.spectral_radius > 1.5 and np.sum(np.abs(np.abs(full.multipliers) - full.spectral_radius) < 1e-7) == 2


def test_the_symmetric_multipliers_are_the_monodromy_restricted_to_the_subspace(orbit):
    """Independent check: the full monodromy matrix from the variational equations,
    restricted to the symmetric basis, has the multipliers shooting reports there."""
    M = pgtcore.monodromy(P, orbit.fixed_point[None, :], 2)
    S = pgtcore.symmetric_basis(3)
    restricted = np.linalg.eigvals(S @ M @ S.T)
    for m in orbit.multipliers:  # the same spectrum (matched by value: conjugate pairs sort either way)
        assert np.abs(restricted - m).min() <= 1e-7
    assert np.abs(S @ M @ (np.eye(12) - S.T @ S) @ S.T).max() < 1e-9  # the subspace is invariant


def test_a_cell_on_it_is_a_periodic_orbit_of_the_subspace_with_its_transverse_multipliers(orbit):
    y0 = orbit.fixed_point[None, :]
    physical = pgtcore.evaluate(P, y0)
    assert pgtcore.Motion(int(physical.motion[0])) == pgtcore.Motion.PERIODIC and physical.period[0] == 2
    assert physical.invariant[0] == 1
    full = pgtcore.shoot(P, orbit.fixed_point[None, :], 2)
    assert physical.spectral_radius[0] == pytest.approx(full.spectral_radius, rel=1e-6) and full.spectral_radius > 1.5
    # off the subspace (planet 1 pushed by 1e-6) nothing holds the cell there: not on the subspace
    pushed = y0.copy()
    pushed[0, 0] += 1e-6
    pushed[0, 6] -= 1e-6  # x_r1 opposite: the kinematic constraint still holds
    off = pgtcore.evaluate(P, pushed, transient_budget=600, resolve_budget=600)
    assert off.invariant[0] == 0
    symmetric = pgtcore.evaluate(P, y0, subspace="symmetric")
    assert pgtcore.Motion(int(symmetric.motion[0])) == pgtcore.Motion.PERIODIC and symmetric.period[0] == 2
    assert symmetric.spectral_radius[0] == pytest.approx(orbit.spectral_radius, rel=1e-6)


def test_the_symmetric_subspace_is_refused_where_it_is_not_invariant():
    with pytest.raises(ValueError, match="subspace"):
        pgtcore.evaluate(P, pgtcore.initial_states(P, np.array([1.0]), np.array([0.0]), planets="first",
                                                  x_s_others=0.5), subspace="symmetric")
    shifted = P.replace(sun_mesh_phases=(0.0, 0.3, 0.6))
    with pytest.raises(ValueError, match="in phase"):
        pgtcore.evaluate(shifted, GUESS, subspace="symmetric")
