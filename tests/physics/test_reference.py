"""The Numba kernel against the independent scipy reference (tests/reference.py)."""

import numpy as np
import pytest

import pgtcore
from pgtcore import Params

from reference import ReferencePGT


def _rectangular(p):
    tables = pgtcore.mesh_tables(p)
    T = 2 * np.pi / p.omega

    def square(cr, scale, offsets):
        single = 1.0 / ((cr - 1) * p.stiffness_ratio + (2 - cr))

        def k(t):
            phase = np.mod(t / T + offsets, 1.0)
            return scale * single * np.where(phase < cr - 1, p.stiffness_ratio, 1.0)

        return k

    cs, cr = tables.contact_ratio_sun, tables.contact_ratio_ring
    gs, gr = tables.sun_phases, tables.ring_phases
    jumps = np.concatenate([np.mod(-gs, 1), np.mod(cs - 1 - gs, 1), np.mod(-gr, 1), np.mod(cr - 1 - gr, 1)]) * T
    return ReferencePGT(p, square(cs, 1.0, gs), square(cr, p.ring_stiffness_ratio, gr), jumps)


def _tabulated(p):
    """Analytic stiffness and friction from pgtcore's tables (tested on their own), but the
    equations of motion, the integration and the events are the reference's."""
    tables = pgtcore.mesh_tables(p)
    T = 2 * np.pi / p.omega
    gs, gr = tables.sun_phases, tables.ring_phases

    def at(t, mesh_type, func, offsets):
        return tables.evaluate(mesh_type, func, np.mod(t / T + offsets, 1.0))

    def h(t):
        return dict(
            h_s=1 + p.mu_s * at(t, 0, 1, gs), h_ps=1 + p.mu_s * at(t, 0, 2, gs), h_2s=1 + p.mu_s * at(t, 0, 3, gs),
            h_r=1 + p.mu_r * at(t, 1, 1, gr), h_pr=1 + p.mu_r * at(t, 1, 2, gr),
        )

    jumps = []
    for t_idx, offsets in ((0, gs), (1, gr)):
        b = tables.breaks[t_idx, : tables.n_pieces[t_idx] + 1]
        jumps.extend(np.mod(b[None, :] - offsets[:, None], 1.0).ravel())
    return ReferencePGT(p, lambda t: at(t, 0, 0, gs), lambda t: at(t, 1, 0, gr), np.array(jumps) * T, h=h)


CELLS = [((1.05, 0.0), "all"), ((2.0, -1.0), "first"), ((-0.5, 1.5), "all")]


@pytest.mark.parametrize("eps", [0.005, 0.03])
def test_rectangular_frictionless_matches_scipy(eps):
    p = Params(stiffness="rectangular", stiffness_ratio=1.6, ring_stiffness_ratio=0.9, mu_s=0.0, mu_r=0.0,
               eps1=eps, eps2=eps)
    ref = _rectangular(p)
    for (x, v), planets in CELLS:
        y0 = pgtcore.initial_states(p, [x], [v], planets=planets, x_s_others=1.02)
        expected = ref.poincare(y0[0], 4, rtol=1e-11, atol=1e-13)
        r = pgtcore.evaluate(p, y0, method="fixed", n_transient=0, n_record=4, steps_per_period=256)
        # RK4 at 256 steps per period: ~1e-9 (measured 4e-10); the reference is good to ~1e-11
        assert np.abs(r.poincare[0] - expected).max() < 5e-9


def test_analytic_stiffness_with_friction_matches_scipy():
    p = Params(eps1=0.03, eps2=0.03, mu_s=0.08, mu_r=0.08)  # friction exaggerated to be visible
    ref = _tabulated(p)
    for (x, v), planets in CELLS[:2]:
        y0 = pgtcore.initial_states(p, [x], [v], planets=planets, x_s_others=1.02)
        expected = ref.poincare(y0[0], 3, rtol=1e-11, atol=1e-13)
        r = pgtcore.evaluate(p, y0, method="fixed", n_transient=0, n_record=3, steps_per_period=256)
        assert np.abs(r.poincare[0] - expected).max() < 5e-9
        frictionless = pgtcore.evaluate(p.replace(mu_s=0.0, mu_r=0.0), y0, method="fixed", n_transient=0,
                                        n_record=3)
        assert np.abs(frictionless.poincare[0] - expected).max() > 1e-4  # friction matters here


@pytest.mark.parametrize("ring", [{}, {"ring_tooth": "external-equivalent"}, {"ring_mesh_stiffness": "sun"}])
def test_zero_friction_reduces_exactly_to_the_frictionless_equations(ring):
    from pgtcore import _kernel as K
    from pgtcore.integration import Integration, prepare

    p = Params(mu_s=0.0, mu_r=0.0, **ring)
    prep = prepare(p, Integration())
    n = p.n_planets
    _, _, _, _, table, breaks, coeffs, offsets = prep.g
    assert np.all(table[:, :, 2 * n : 7 * n] == 1.0)
    if ring.get("ring_mesh_stiffness") == "sun":
        # the kernel's own coefficients at every RK4 stage time: k_r1 == k_s1 (Eq. 26 read
        # literally); a step straddling a piece would extrapolate a series and break this
        np.testing.assert_allclose(table[:, :, n], table[:, :, 0], rtol=0, atol=1e-12)
    c = np.empty(7 * n + 1)
    K.coefficients_at(n, 0.3, prep.grid.piece[50], prep.grid.wrap[50], breaks, coeffs, offsets, prep.model, c)
    assert np.all(c[2 * n : 7 * n] == 1.0)
