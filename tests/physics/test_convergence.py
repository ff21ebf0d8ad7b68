"""Convergence order of the Poincare map under step refinement, with and without event
location, on a periodic orbit with contact loss (Table 1, omega = 2.7, eps = 0.02, on the
external-equivalent tooth model: under the default internal model that cell is chaotic)."""

import numpy as np
import pytest

import pgtcore
from pgtcore import Motion, Params


@pytest.fixture(scope="module")
def orbit():
    p = Params(eps1=0.02, eps2=0.02, ring_tooth="external-equivalent")
    r = pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0]), n_transient=600, n_record=6, early_stop=False)
    assert r.motion[0] == Motion.PERIODIC and r.period[0] == 3
    assert r.separation[0] and r.n_separation[0] >= 2  # the orbit loses contact
    return p, r.poincare[0, -1][None]


def _orders(p, start, locate, steps):
    def end(spp):
        return pgtcore.evaluate(p, start, n_transient=0, n_record=3, steps_per_period=spp, early_stop=False,
                                event_location=locate).poincare[0, -1]

    reference = end(8192)
    errors = np.array([np.abs(end(s) - reference).max() for s in steps])
    return errors, np.log2(errors[:-1] / errors[1:])


def test_event_location_keeps_fourth_order(orbit):
    p, start = orbit
    errors, orders = _orders(p, start, True, [32, 64, 128, 256])
    assert np.all((orders > 3.7) & (orders < 4.3)), (errors, orders)  # measured 3.99, 4.00, 3.99


@pytest.mark.slow  # the contrast to the fourth order (16 s of fixed steps); test_event_location_keeps_fourth_order stays in make test
def test_without_event_location_the_order_collapses(orbit):
    p, start = orbit
    errors, orders = _orders(p, start, False, [32, 64, 128, 256])
    assert orders.mean() < 2.0, (errors, orders)  # measured 0.8, 1.6, 0.2
    located, _ = _orders(p, start, True, [256])
    assert errors[-1] > 1e4 * located[0]
