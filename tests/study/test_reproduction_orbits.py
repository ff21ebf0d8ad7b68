"""paper.orbits, the reproduction's search for the orbits the grid lacks, against brute force
on Fig. 10's variant (harmonic, mu 0, ring phase 0, omega 2.7), whose period-1 orbit doubles
at eps ~ 0.0284 (tests/physics/test_continuation.py): past it Newton on P^2 from the record's
near-returns finds the stable period-2 orbit the map itself settles on; before it the only
nearby solution of P^2(x) = x is the period-1 orbit, which is refused (least period 1)."""

from __future__ import annotations

import numpy as np

import pgtcore
from paper import orbits

HARMONIC = pgtcore.Params(**pgtcore.preset_fields("harmonic-frictionless-phase-0"), omega=2.7)


def _at(eps: float) -> pgtcore.Params:
    return HARMONIC.replace(eps1=eps, eps2=eps)


def test_newton_from_near_returns_finds_the_doubled_orbit_brute_force_settles_on():
    p = _at(0.031)
    start = pgtcore.initial_states(p, np.array([1.1]), np.array([0.0]))
    # seeds from the record of a transient near its attractor: the stable period-2 orbit is
    # weakly stable here (|mu| 0.93), and after 50 periods the state may still pass the
    # period-1 saddle, whose near-returns seed only unstable orbits (3.59, 4.42: an AVX2 host,
    # where the P2 appears from 150 periods on)
    cells = pgtcore.stroboscopic(p, start, 200)[[-1]]
    seeds, dist = orbits.seeds(p, cells, 2, 32, {})
    assert len(seeds) and np.all(np.diff(dist) >= 0)  # ranked by their 2-return
    found, converged = orbits.newton_search(p, seeds, 2, {}, enough=4)
    assert converged >= len(found) >= 1
    for a in found:  # distinct: no cycle point of one is another's (its two phases are one orbit)
        assert all(not orbits._same(np.array(a.state), np.vstack([np.array(b.state), pgtcore.period_map(p, np.array(
            [b.state]))])) for b in found if b is not a)
    orbit = found[0]  # the least unstable first
    assert orbit.radius < 1.0 and orbit.settled is not None and orbit.settled < 1e-6
    settled = pgtcore.stroboscopic(p, start, 4000)[-2:]  # brute force, no Newton
    x = np.array(orbit.state)
    assert min(np.abs(settled - x).max(axis=1)) < 1e-8


def test_the_period_one_orbit_is_no_period_two_find():
    p = _at(0.02)
    start = pgtcore.initial_states(p, np.array([1.1]), np.array([0.0]))
    cells = pgtcore.stroboscopic(p, start, 50)[[-1]]
    seeds, _ = orbits.seeds(p, cells, 2, 16, {})
    found, converged = orbits.newton_search(p, seeds, 2, {})
    assert converged >= 1 and found == []  # Newton converges, to P1: refused
    one, _ = orbits.newton_search(p, seeds, 1, {})
    assert len(one) == 1 and one[0].radius < 1.0
