import math

import numpy as np
import pytest

import pgtcore
from pgtcore import ParameterError, Params


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"zeta_s": -0.01}, "zeta_s"),
        ({"zeta_r": -1.0}, "zeta_r"),
        ({"D1": -0.5}, "D1"),
        ({"omega": math.nan}, "omega"),
        ({"eps1": math.inf}, "eps1"),
        ({"omega": 0.0}, "omega"),
        ({"mu_s": -0.1}, "mu_s"),
        ({"o_p": 0.0}, "o_p"),
        ({"n_planets": 0}, "n_planets"),
        ({"stiffness": "spline"}, "stiffness"),
        ({"z_ring": 120}, "z_ring"),
        ({"addendum_coef": 0.4}, "addendum_coef"),  # contact ratio below 1
        ({"sun_mesh_phases": (0.0, 0.1)}, "sun_mesh_phases"),
        ({"harmonic_amplitude": 1.2}, "harmonic_amplitude"),
        ({"ring_tooth": "external"}, "ring_tooth"),
        ({"ring_mesh_stiffness": "ring"}, "ring_mesh_stiffness"),
        ({"ring_mesh_stiffness": "sun", "ring_stiffness_ratio": 1.3}, "ring_stiffness_ratio"),  # k_r = k_s
    ],
)
def test_invalid_values_name_the_field(changes, field):
    with pytest.raises(ParameterError) as err:
        Params(**changes)
    assert err.value.field == field
    assert field in str(err.value)


def test_contact_ratio_error_is_explicit():
    with pytest.raises(ParameterError, match="contact ratio"):
        Params(addendum_coef=0.4)


def test_table_1_defaults():
    p = Params()
    assert (p.omega, p.F1, p.F2, p.zeta_s, p.zeta_r, p.D1, p.D2, p.mu_s, p.mu_r) == (2.7, 0.18, 0.18, 0.06, 0.06, 1.0, 1.0, 0.02, 0.02)
    assert (p.o_s, p.o_p, p.o_c, p.n_planets) == (0.8, 0.65, 0.9, 3)
    assert (p.z_sun, p.z_planet, p.z_ring, p.module, p.pressure_angle_deg) == (27, 48, 123, 5.0, 20.0)
    assert p.stiffness == "analytic"
    assert (p.ring_tooth, p.ring_mesh_stiffness) == ("internal", "own")


def test_bad_initial_states_are_rejected():
    p = Params()
    with pytest.raises(ValueError, match="shape"):
        pgtcore.evaluate(p, np.zeros((2, 10)))
    with pytest.raises(ValueError, match="NaN"):
        pgtcore.evaluate(p, np.full((1, 12), np.nan))
    bad = np.zeros((1, 12))
    bad[0, 0] = 0.5  # x_s1 alone: breaks x_s,i + x_r,i = const
    with pytest.raises(ValueError, match="kinematic constraint"):
        pgtcore.evaluate(p, bad)
    with pytest.raises(ValueError, match="steps_per_period"):
        pgtcore.evaluate(p, np.zeros((1, 12)), steps_per_period=2)


def test_initial_states_respect_the_constraint():
    p = Params()
    for planets in ("all", "first"):
        y = pgtcore.initial_states(p, [0.3, -2.0], [1.0, 0.5], x_r=0.2, planets=planets)
        pgtcore.check_states(p, y)
        assert np.allclose(y[:, 0], [0.3, -2.0]) and np.allclose(y[:, 3], [1.0, 0.5])
    first = pgtcore.initial_states(p, [0.3], [1.0], planets="first")
    assert np.all(first[0, 1:3] == 0.0)
