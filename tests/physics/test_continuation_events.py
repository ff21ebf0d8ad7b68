"""The continuation's step control against its own fine-step run: with the default settings
a branch finds the events (kind, order, position, the unstable multipliers on both sides)
that a run with a ten times smaller largest step finds, on the two cases where the defaults
used to merge a Neimark-Sacker with a period doubling into one impossible event (Table 1 at
omega 2.7: the P1 branch in eps, issue 29; and in F at eps 0.03). Also: the test functions
and the typing rule themselves, one row per event, and why a branch switch found nothing."""

from __future__ import annotations

import numpy as np
import pytest

import pgtcore
from pgtcore import Params
from pgtcore.continuation import (Bifurcation, Branch, continue_orbit, crossing, signature,
                                  switch_period_doubling)
from pgtcore.errors import FieldError

# (start parameters, continued parameter, bounds, what the fine run finds: kind and position)
CASES = {
    "eps": (Params(omega=2.7, eps1=0.005, eps2=0.005), "eps", (0.005, 0.1),
            [("grazing", 0.005250), ("neimark-sacker", 0.013463), ("grazing", 0.015022),
             ("neimark-sacker", 0.035750), ("period-doubling", 0.038257)]),
    "F": (Params(omega=2.7, eps1=0.03, eps2=0.03, F1=0.05, F2=0.05), "F", (0.05, 0.3),
          [("period-doubling", 0.141149), ("neimark-sacker", 0.151049)]),
}
FINE = dict(ds=0.005, ds_max=0.005)  # ten times below the default ds_max 0.05
POSITION_TOL = 1e-6  # both runs bracket each event to 1e-7 in arclength (|dlam/dsigma| <= 1)


def _start(p: Params) -> np.ndarray:
    """On the period-1 orbit at `p`, reached along its branch from Table 1's eps 0.005 at the
    default load, where the map iterated from (1.1, 0) lands on it. Iterating the map at `p`
    itself is a sample where P1 coexists with a chaotic set: at eps 0.03, F 0.05 the AVX2 host's
    (1.1, 0) reached P1 within 400 periods, while on an AVX-512 (Zen 5) host all 144 cells of a
    12 x 12 grid of (-3, 3)^2 stay chaotic (lambda T ~0.17) and Newton from there finds nothing."""
    easy = Params(omega=p.omega)
    x = pgtcore.stroboscopic(easy, pgtcore.initial_states(easy, [1.1], [0.0])[0][None], 400)[-1]
    for parameter, field in (("eps", "eps1"), ("F", "F1")):
        there, here = getattr(p, field), getattr(easy, field)
        if there != here:
            branch = continue_orbit(easy, x, 1, parameter, (min(here, there), max(here, there)),
                                    direction=1 if there > here else -1)
            assert branch.values[-1] == pytest.approx(there, abs=1e-9), (parameter, branch.stop)
            x = branch.states[-1]
            easy = easy.replace(**{field: there, field[:-1] + "2": there})
    return x


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[Branch, Branch]]:
    out = {}
    for name, (p, parameter, bounds, _) in CASES.items():
        x = _start(p)
        out[name] = (continue_orbit(p, x, 1, parameter, bounds), continue_orbit(p, x, 1, parameter, bounds, **FINE))
    return out


def _consistent(bif: Bifurcation) -> None:
    """The type agrees with the change of the unstable count across the located point."""
    if bif.kind in ("grazing", "contact-sequence"):
        return
    change = abs(bif.evidence["unstable_right"] - bif.evidence["unstable_left"])
    if bif.kind == "neimark-sacker":
        assert change == 2, bif.evidence
        assert abs(complex(*bif.evidence["multiplier"]).imag) > 1e-6
    elif bif.evidence.get("multiplicity", 1) == 2:
        assert change == 2, bif.evidence
    else:
        assert change == 1, bif.evidence


@pytest.mark.slow  # the Table 1 kernels' first compile (~150 s), then ~15 s for the four branches
@pytest.mark.parametrize("case", list(CASES))
def test_defaults_find_what_a_fine_run_finds(case, runs):
    default, fine = runs[case]
    expected = CASES[case][3]
    for branch in (default, fine):
        assert branch.stop == "bounds"
        got = [(b.kind, b.value) for b in branch.bifurcations]
        assert [k for k, _ in got] == [k for k, _ in expected], got
        for (_, v), (_, e) in zip(got, expected):
            assert abs(v - e) < 5e-6  # the positions the fine run gives, as printed to 6 digits
        for b in branch.bifurcations:
            _consistent(b)
            assert b.tolerance <= 1e-7 and b.evidence.get("located", True)
    for d, f in zip(default.bifurcations, fine.bifurcations):
        assert d.kind == f.kind and abs(d.value - f.value) < POSITION_TOL
        for side in ("unstable_left", "unstable_right"):
            assert d.evidence.get(side) == f.evidence.get(side)
    # the counts along the branch agree with the events: between two stability events the
    # count is the one the events say
    counts = (np.abs(default.multipliers) > 1).sum(axis=1)
    for b in default.bifurcations:
        if "unstable_left" in b.evidence:
            i, j = b.between
            assert counts[i] == b.evidence["unstable_left"] or counts[j] == b.evidence["unstable_right"]
    assert len(default) < len(fine)  # refined where it matters, not everywhere


def test_signature_and_crossing():
    """det(J -+ I) from the multipliers: a complex pair never changes their signs; one real
    multiplier through +1 or -1 changes one of them and the count by 1."""
    inside = np.array([0.9 + 0.3j, 0.9 - 0.3j, 0.5, -0.5])
    assert signature(inside) == (0, 1, 1, 0, 0, 0)
    assert signature(np.array([1.1 + 0.3j, 1.1 - 0.3j, 1.5, -1.2])) == (4, -1, -1, 2, 1, 1)
    pair_out = np.array([1.1 + 0.3j, 1.1 - 0.3j, 0.5, -0.5])
    plus_out = np.array([0.9 + 0.3j, 0.9 - 0.3j, 1.2, -0.5])
    minus_out = np.array([0.9 + 0.3j, 0.9 - 0.3j, 0.5, -1.2])
    assert crossing(signature(inside), signature(inside)) == ""
    assert crossing(signature(inside), signature(pair_out)) == "double"
    assert crossing(signature(inside), signature(plus_out)) == "plus"
    assert crossing(signature(plus_out), signature(inside)) == "plus"
    assert crossing(signature(inside), signature(minus_out)) == "minus"
    # a pair going in while a real goes out through -1 (issue 29's 2 -> 1): two events
    assert crossing(signature(pair_out), signature(minus_out)) is None
    assert crossing(signature(plus_out), signature(minus_out)) is None


def _bif(kind: str, value: float, state: np.ndarray, cycle: np.ndarray | None = None) -> Bifurcation:
    return Bifurcation(kind, value, state, 1 if cycle is None else len(cycle), np.zeros(2, complex), 1e-7, (0, 1),
                       {}, cycle)


def test_same_event_is_one_row():
    x = np.array([1.0, 0.2, -0.3, 0.1])
    a = _bif("fold", 0.5, x)
    assert a.same_as(_bif("fold", 0.5 + 1e-8, x + 1e-7))
    assert not a.same_as(_bif("period-doubling", 0.5, x))
    assert not a.same_as(_bif("fold", 0.5001, x))
    assert not a.same_as(_bif("fold", 0.5, -x))  # a symmetric copy is another orbit
    # a period-2 orbit is the same from either of its Poincare points
    y = np.array([0.4, -0.1, 0.2, 0.0])
    two = _bif("period-doubling", 0.3, x, np.array([x, y]))
    assert _bif("period-doubling", 0.3, y, np.array([y, x])).same_as(two)


@pytest.mark.slow  # Table 1 kernels (shared with the cases above)
def test_switch_that_finds_nothing_says_why(runs):
    """A 'period doubling' where no multiplier is near -1 (a stable point of the branch):
    every try (both signs, two amplitudes) is reported with its outcome."""
    default, _ = runs["eps"]
    p = CASES["eps"][0]
    fake = Bifurcation("period-doubling", float(default.values[0]), default.states[0], 1, default.multipliers[0],
                       1e-7, (0, 1), {})
    with pytest.raises(FieldError) as err:
        switch_period_doubling(p, fake, "eps", (0.005, 0.1), max_points=5)
    message = err.value.message
    assert err.value.field == "bifurcation"
    for attempt in ("+0.01:", "-0.01:", "+0.001:", "-0.001:"):
        assert attempt in message, message


def test_collision_outside_the_circle_is_no_event_but_refined():
    """Two real multipliers outside meeting as a complex pair: no crossing (the count and
    det(J -+ I) stay), but not one event either, so the step is refined, and nothing located."""
    reals = signature(np.array([1.3, 1.2, 0.5, -0.5]))
    pair = signature(np.array([1.25 + 0.1j, 1.25 - 0.1j, 0.5, -0.5]))
    assert reals[:3] == pair[:3] and crossing(reals, pair) is None


@pytest.mark.slow  # Table 1 kernels (shared with the cases above)
def test_stable_window_between_the_events_is_real(runs):
    """Brute force (the stroboscopic map, no Newton): between the Neimark-Sacker at eps
    0.03575 and the period doubling at 0.03826 the period-1 orbit is stable, as the default
    run now says (the old defaults called it unstable throughout: 2 -> 1 unstable); a
    perturbation of it decays."""
    default, _ = runs["eps"]
    ns, pd = (b for b in default.bifurcations if b.kind in ("neimark-sacker", "period-doubling") and b.value > 0.03)
    inside = np.nonzero((default.values > ns.value) & (default.values < pd.value))[0]
    assert len(inside) and default.stable[inside].all()
    k = int(inside[0])
    p = CASES["eps"][0].replace(eps1=float(default.values[k]), eps2=float(default.values[k]))
    x = default.states[k]
    start = x.copy()
    start[:p.n_planets] += 1e-3  # every sun mesh alike: the kinematic constraint holds
    orbit = pgtcore.stroboscopic(p, start[None], 800)
    d0 = np.abs(start - x).max()
    d = np.abs(orbit[-1] - x).max()
    assert d < 0.2 * d0, (d0, d)
