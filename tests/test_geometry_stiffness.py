import numpy as np
import pytest

from pgtcore import Params
from pgtcore.geometry import train_geometry
from pgtcore.mesh import mesh_tables
from pgtcore.stiffness import mesh_stiffness, pair_stiffness


def table1_geometry():
    return train_geometry(27, 48, 123, 5.0, 20.0, 1.0, 1.25)


def test_contact_ratios_of_table_1():
    geo = table1_geometry()
    assert geo.sun_planet.contact_ratio == pytest.approx(1.6886, abs=1e-3)
    assert geo.planet_ring.contact_ratio == pytest.approx(1.9352, abs=1e-3)


def test_pitch_point_lies_inside_the_active_path():
    geo = table1_geometry()
    for pair in (geo.sun_planet, geo.planet_ring):
        assert 0 < pair.pitch_xi < pair.path_length
        # the arms meet the base tangent points' separation: external S_s + S_ps = a sin(alpha)
    s_s, s_ps = geo.sun_planet.arms(np.array([0.0, 5.0]))
    a = geo.sun.pitch_radius + geo.planet.pitch_radius
    assert np.allclose(s_s + s_ps, a * np.sin(np.radians(20)))


def _kw(temperature):
    return dict(E=206e3, nu=0.3, width=30.0, bore_ratio=0.5, temperature=temperature,
                gamma=11.5e-6, rise_root=5.0, rise_tip=20.0, line_load=300.0)


def _mesh_k(which, temperature, n=4000):
    geo = table1_geometry()
    pair = geo.sun_planet if which == "sun_planet" else geo.planet_ring
    phase = (np.arange(n) + 0.5) / n
    k, share = mesh_stiffness(lambda xi: pair_stiffness(geo, which, xi, **_kw(temperature)), pair, phase)
    return phase, k, share, pair


def test_mean_mesh_stiffness_is_of_the_iso_6336_order():
    # ISO 6336-1 c_gamma_alpha ~ 20 N/(mm um) for solid steel spur gears of standard basic rack.
    _, k, _, _ = _mesh_k("sun_planet", temperature=False)
    per_width = k.mean() / 30.0 / 1e3  # N/mm per mm width -> N/(mm um)
    assert 14.0 < per_width < 26.0


def test_double_single_ratio_is_plausible_and_jumps_at_contact_ratio_minus_one():
    phase, k, share, pair = _mesh_k("sun_planet", temperature=False)
    double = phase < pair.contact_ratio - 1
    ratio = k[double].mean() / k[~double].mean()
    assert 1.3 < ratio < 2.0
    assert np.all(share[~double] == 1.0)
    assert np.all((share[double] > 0.2) & (share[double] < 0.8))


def test_temperature_effect_softens_the_mesh_by_a_few_percent():
    for which in ("sun_planet", "planet_ring"):
        _, cold, _, _ = _mesh_k(which, temperature=False)
        _, hot, _, _ = _mesh_k(which, temperature=True)
        change = hot.mean() / cold.mean() - 1.0
        assert -0.20 < change < -0.01  # documented direction: series temperature compliance


def test_tables_reproduce_the_stiffness_and_are_normalised():
    p = Params()
    tables = mesh_tables(p)
    phase, k, _, _ = _mesh_k("sun_planet", temperature=True)
    assert np.allclose(tables.evaluate(0, 0, phase), k / tables.mean_sun_stiffness, rtol=1e-7, atol=0)
    x, w = np.polynomial.legendre.leggauss(40)
    mean = 0.0
    b = tables.breaks[0, : tables.n_pieces[0] + 1]
    for lo, hi in zip(b[:-1], b[1:]):
        mean += 0.5 * (hi - lo) * w @ tables.evaluate(0, 0, lo + 0.5 * (x + 1) * (hi - lo))
    assert mean == pytest.approx(1.0, abs=1e-9)


def test_tables_are_built_once_per_geometry():
    a = mesh_tables(Params(omega=1.0, eps1=0.1))
    b = mesh_tables(Params(omega=4.0, F1=0.05, mu_s=0.0))
    assert a is b
    assert mesh_tables(Params(z_sun=30, z_ring=126)) is not a


def test_rectangular_and_harmonic_models():
    rect = mesh_tables(Params(stiffness="rectangular", stiffness_ratio=1.8, ring_stiffness_ratio=1.3))
    cr = rect.contact_ratio_sun
    phase = np.array([0.1, 0.5, 0.8])
    single = 1.0 / ((cr - 1) * 1.8 + (2 - cr))
    assert np.allclose(rect.evaluate(0, 0, phase), single * np.array([1.8, 1.8, 1.0]))
    harm = mesh_tables(Params(stiffness="harmonic", harmonic_amplitude=0.3, ring_stiffness_ratio=1.3))
    ph = np.linspace(0, 0.999, 50)
    assert np.allclose(harm.evaluate(0, 0, ph), 1 + 0.3 * np.cos(2 * np.pi * ph), atol=1e-12)
    assert np.allclose(harm.evaluate(1, 0, ph), 1.3 * (1 + 0.3 * np.cos(2 * np.pi * ph)), atol=1e-12)


def test_default_mesh_phases_follow_geometry():
    tables = mesh_tables(Params())
    assert np.all(tables.sun_phases == 0.0)  # 27 / 3 is an integer: sun meshes in phase
    assert np.allclose(tables.ring_phases, tables.ring_phases[0])  # 123 / 3 too
    assert 0.0 <= tables.ring_phases[0] < 1.0
    custom = mesh_tables(Params(ring_mesh_phase=0.25, sun_mesh_phases=(0.0, 0.1, 0.2)))
    assert np.allclose(custom.ring_phases, 0.25)
    assert np.allclose(custom.sun_phases, [0.0, 0.1, 0.2])
