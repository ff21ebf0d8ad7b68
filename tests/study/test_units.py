"""Physical units (worker/study/units.py): parameters derived from a spec's physical section by the
scaling of the paper's Sect. 2.4 (t = w_n tau, x = X / D0), checked by hand arithmetic; every
model parameter documented with a unit; errors at the physical field."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from api.spec import load_spec
from worker.study import units
from worker.study import SpecError, Study, parameter_table

BASE = {"scan": {"name": "eps", "values": [0.1, 0.14]}, "grid": {"x": {"coord": "x_s", "num": 3},
                                                                  "y": {"coord": "v_s", "num": 2}}}


def spec(**physical) -> dict:
    return {**BASE, "physical": physical}


def test_speed_load_and_backlash_give_omega_f_and_d():
    # Table 1 gears: z_s 27, z_r 123; sun at 3000 rpm, ring fixed: the carrier turns at
    # 3000 * 27 / 150 rpm and a sun tooth meets 27 planet teeth a relative turn:
    # f_mesh = 27 * (3000 - 540) / 60 = 1107 Hz; w_n = 2 pi 250 Hz -> omega = 1107 / 250
    s = Study.from_spec(spec(D0_um=10, omega_n_hz=250, input_speed_rpm=3000))
    assert s.base.omega == pytest.approx(1107 / 250, rel=1e-12)
    # k_sp 400 N/um, D0 10 um: F = load / (k_sp D0) = 600 N / 4000 N
    s = Study.from_spec(spec(D0_um=10, mesh_stiffness_N_per_um=400, equivalent_mass_kg=2.0, load_N=600,
                             backlash_um=25))
    assert s.base.F1 == s.base.F2 == pytest.approx(0.15)
    assert s.base.D1 == s.base.D2 == pytest.approx(2.5)
    # a torque on the sun: the load per planet is T / (r_b,sun * N); r_b = 27 * 5 mm cos 20 deg / 2
    s = Study.from_spec(spec(D0_um=10, mesh_stiffness_N_per_um=400, equivalent_mass_kg=2.0, input_torque_Nm=100))
    load = 100 / (27 * 5e-3 * math.cos(math.radians(20)) / 2 * 3)
    assert s.base.F1 == pytest.approx(load / 4000, rel=1e-12)


def test_omega_n_from_stiffness_and_mass():
    p = load_spec(spec(D0_um=10, mesh_stiffness_N_per_um=400, equivalent_mass_kg=2.0)).physical
    assert p.omega_n == pytest.approx(math.sqrt(400e6 / 2.0))


def test_axes_in_physical_units():
    s = load_spec({**spec(D0_um=10, omega_n_hz=250), "scan": {"name": "omega", "values": [4.0, 4.4]}})
    assert units.axis(s, "x_s1") == ("X_s1 (um)", 10)
    label, factor = units.axis(s, "v_s1")
    assert label == "V_s1 (mm/s)" and factor == pytest.approx(10e-3 * 2 * math.pi * 250)
    assert units.axis(s, "omega") == ("f_mesh = omega w_n / 2 pi (Hz)", pytest.approx(250))
    assert units.axis(s, "omega", physical=False) == ("omega = w_mesh / w_n", 1.0)
    assert units.axis(s, "t") == ("tau (ms)", pytest.approx(1e3 / (2 * math.pi * 250)))
    assert units.axis(load_spec(BASE), "x_s1") == ("x_s1 / D0", 1.0)  # no physical section: the scale named
    assert units.axis(s, "eps1") == ("eps1 x D0 (um)", 10)


def test_a_derived_parameter_set_twice_is_an_error_at_the_physical_field():
    with pytest.raises(SpecError) as err:
        Study.from_spec({**spec(D0_um=10, omega_n_hz=250, input_speed_rpm=3000), "params": {"omega": 4.0}})
    assert err.value.field == "physical.input_speed_rpm" and "params.omega" in err.value.message
    with pytest.raises(SpecError) as err:
        Study.from_spec({**spec(D0_um=10, omega_n_hz=250, input_speed_rpm=3000),
                         "scan": {"name": "omega", "values": [4.0]}})
    assert err.value.field == "physical.input_speed_rpm"
    with pytest.raises(ValidationError, match="omega_n_hz"):
        load_spec(spec(D0_um=10))  # no time scale
    with pytest.raises(ValidationError, match="mesh_stiffness_N_per_um"):
        load_spec(spec(D0_um=10, omega_n_hz=200, load_N=100))  # a load in N needs k_sp


def test_every_parameter_has_a_unit_and_a_description():
    rows = parameter_table()
    for row in rows:
        assert row["description"], row["name"]
        assert row["unit"] or row["kind"] in ("str", "bool"), row["name"]
    physical = {r["name"]: r for r in units.physical_table()}
    assert physical["input_speed_rpm"]["unit"] == "rpm" and physical["input_speed_rpm"]["derives"] == ["omega"]
    assert physical["mesh_stiffness_N_per_um"]["unit"] == "N/um"


def test_a_negative_transmission_error_amplitude_is_refused_at_its_field():
    """eps1 < 0 used to run (the same motion half a period later, reported as another study)."""
    with pytest.raises(SpecError) as err:
        Study.from_spec({**BASE, "scan": {"name": "omega", "values": [4.0]}, "params": {"eps1": -0.1}})
    assert err.value.field == "params.eps1" and ">= 0" in err.value.message
    with pytest.raises(SpecError) as err:
        Study.from_spec({**BASE, "scan": {"name": "eps", "values": [-0.1, 0.1]}})
    assert err.value.field.startswith("scan.values")
