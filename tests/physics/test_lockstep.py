"""The SIMD lockstep kernel against the scalar reference: a lane's step is the scalar step
bit for bit (the same operations per lane, the regimes as selects), a period with located
events too (crossing lanes redone by the scalar step), whole cells too (every result of
evaluate, whatever the lanes, serial or on threads), and the lane loop is vector code."""

from __future__ import annotations

import re

import numba
import numpy as np
import pytest

import pgtcore
from pgtcore import _kernel as K
from pgtcore._kernel import lockstep as L
from pgtcore._kernel.cache import LiteralEntry
from pgtcore.errors import FieldError
from pgtcore.integration import Integration, prepare

CONTACT_LOSS = pgtcore.Params(omega=2.7, eps1=0.02, eps2=0.02)
SECT42 = pgtcore.Params(omega=4.4, eps1=0.14, eps2=0.14, F1=0.1, F2=0.1)


def _lane_buffer(prep, n: int, W: int, y: np.ndarray) -> np.ndarray:
    """The lane buffer of W lanes holding the cells of y (rows) in its first lanes; the rest
    at rest, separated."""
    rows = L.lane_rows.py_func(n)
    B = np.zeros(rows[-1] * W)
    Y = B[:4 * n * W].reshape(4 * n, W)
    Y[:, :len(y)] = y.T
    B[rows[10] * W:(rows[10] + 2 * n) * W] = _regimes(prep, Y, n).ravel()
    return B


def _regimes(prep, y: np.ndarray, n: int) -> np.ndarray:
    d = np.array([prep.model[K.P_D1]] * n + [prep.model[K.P_D2]] * n)[:, None]
    x = np.concatenate([y[:n], y[2 * n:3 * n]])
    return np.where(x >= d, 1, np.where(x <= -d, -1, 0)).astype(np.int64)


@pytest.mark.parametrize("p", [CONTACT_LOSS, SECT42])
def test_lockstep_periods_with_crossings_are_the_scalar_periods_bit_for_bit(p):
    """11 cells on 32 lanes (21 dead lanes computed, never redone), brute force: 3 transient
    periods in lockstep, then the 2-period record (the cell's own scalar stage); each cell's
    end state is the scalar kernel's stroboscopic state bit for bit."""
    prep = prepare(p, Integration())
    n = p.n_planets
    rng = np.random.default_rng(7)
    cells, periods = 11, 3 + 2
    y0 = pgtcore.initial_states(p, rng.uniform(-3, 3, cells), rng.uniform(-3, 3, cells))
    got = pgtcore.evaluate(p, y0, parallel=False, kernel="lockstep", method="fixed",
                           n_transient=3, n_record=2, early_stop=False)
    regimes = []
    for c in range(cells):
        out = np.empty((periods, 4 * n))
        K.poincare_periods(n, y0[c], periods, prep.g, prep.model, prep.model_lin, True, 1e3, out)
        np.testing.assert_array_equal(got.final_state[c], out[-1])
        regimes.append(_regimes(prep, out[-1][:, None], n)[:, 0])
    assert np.ptp(np.array(regimes), axis=0).max() > 0  # the lanes sit in different regimes: the selects matter


@pytest.mark.parametrize("p", [CONTACT_LOSS, SECT42.replace(mu_s=0.05, mu_r=0.05)])
def test_the_redo_coefficients_are_the_scalar_ones_bit_for_bit(p):
    """The lockstep redo's coefficients (series summed side by side) at event-like times of
    every grid step: the scalar coefficients_at's numbers exactly, friction terms included."""
    from pgtcore._kernel import lockstep as L

    scalar, interleaved = LiteralEntry(K.coefficients_at), LiteralEntry(L._coefficients_interleaved)
    prep = prepare(p, Integration())
    n = p.n_planets
    tau0, dtau, piece, wrap, _, breaks, coeffs, offsets = prep.g
    rng = np.random.default_rng(3)
    ref = np.empty(K.n_coefficients(n))
    got = np.empty_like(ref)
    for s in range(len(tau0)):
        for th in (0.0, rng.uniform(), rng.uniform(), 1.0):
            tau = tau0[s] + th * dtau[s]
            scalar(n, tau, piece[s], wrap[s], breaks, coeffs, offsets, prep.model, ref)
            interleaved(n, tau, piece[s], wrap[s], breaks, coeffs, offsets, prep.model, got)
            np.testing.assert_array_equal(got, ref)


SETTINGS = [dict(method="fixed", n_transient=120, n_record=32), dict(transient_budget=400, n_record=32),
            dict(method="fixed", n_transient=0, n_record=8)]


@pytest.mark.parametrize("p", [CONTACT_LOSS, pytest.param(SECT42, marks=pytest.mark.slow)])
@pytest.mark.parametrize("settings", SETTINGS)
def test_lockstep_cells_equal_the_scalar_cells(p, settings):
    """80 cells on 32 lanes: lanes refilled from the block, narrowing, the scalar tail; on two
    threads, two groups of 40 cells; and 10 cells, too few for the lanes (the scalar kernel);
    the scalar kernel on two threads (16 parts of 5 cells). Each against the serial scalar
    kernel without orbit sharing on the same cells: the staged chaos verdict (settle) is
    taken over the call's cells together."""
    xs, vs = np.meshgrid(np.linspace(-3, 3, 10), np.linspace(-3, 3, 8), indexing="ij")
    y0 = pgtcore.initial_states(p, xs.ravel(), vs.ravel())
    refs = {cells: pgtcore.evaluate(p, y0[:cells], parallel=False, kernel="scalar", share_orbits=False, **settings)
            for cells in (80, 10)}
    kinds = set(refs[80].motion.tolist())
    assert pgtcore.Integration().lanes == 32 and not K.runs_in_lanes(10, 32) and K.runs_in_lanes(11, 32)
    for kernel, parallel, cells in (("lockstep", False, 80), ("lockstep", True, 80), ("lockstep", False, 10),
                                    ("scalar", True, 80)):
        ref = refs[cells]
        got = pgtcore.evaluate(p, y0[:cells], parallel=parallel, kernel=kernel, threads=2, **settings)
        for name in ref.keys():
            if isinstance(ref[name], np.ndarray):
                np.testing.assert_array_equal(got[name], ref[name], err_msg=f"{name}, {cells} cells, "
                                              f"{kernel}, parallel {parallel}")
    if settings.get("n_transient", 1) > 0 and p is SECT42:
        assert len(kinds) >= 2, kinds  # more than one kind of cell


@pytest.mark.slow  # the lane loop compiled afresh for its assembly (23 s of LLVM; Numba keeps no assembly of cached code)
def test_the_lane_loop_is_vector_code():
    """The lane loops of the RK4 step compile to packed double instructions (ymm or zmm), and
    the only scalar arithmetic left is on the step's shared numbers (loads, h / 2, h / 6: 17
    instructions here): constant widths leave no remainder loops and no fall-back behind
    runtime alias checks (the old kernel, at a runtime width, had 152 scalar to 201 packed)."""
    p = CONTACT_LOSS
    prep = prepare(p, Integration())
    n = p.n_planets
    table = prep.g[4]
    # the same function compiled afresh (Numba gives no assembly of code loaded from its
    # cache), at the kernel's constant planet count and width
    fresh = numba.njit(inline="always", fastmath=False, error_model="numpy")(L.rk4_lanes.py_func)

    @numba.njit(fastmath=False, error_model="numpy")
    def one_step(B, h, c0, cm, c1, model, regime):
        fresh(3, 32, B, h, c0, cm, c1, model, regime, False)

    B = _lane_buffer(prep, n, 32, np.zeros((1, 4 * n)))
    one_step(B, 0.01, table[0, 0], table[0, 1], table[0, 2], prep.model, np.ones(2 * n, dtype=np.int64))
    asm = one_step.inspect_asm(one_step.signatures[0])
    packed = re.findall(r"\bv(?:mul|add|sub)pd\s+[^\n]*%[yz]mm", asm)
    scalar = re.findall(r"\bv(?:mul|add|sub)sd\b", asm)
    assert len(packed) >= 1000 and len(scalar) <= 32, (len(packed), len(scalar))


def test_kernel_and_lanes_are_checked():
    with pytest.raises(FieldError, match="kernel"):
        Integration(kernel="gpu")  # type: ignore[arg-type]
    for lanes in (0, 5, 8, 16, 128):  # the compiled width only
        with pytest.raises(FieldError, match="lanes"):
            Integration(lanes=lanes)
    assert not Integration(event_location=False).lockstep  # the scalar kernel then
