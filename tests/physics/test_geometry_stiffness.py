import numpy as np
import pytest

from pgtcore import Params
from pgtcore.geometry import Gear, involute, train_geometry
from pgtcore.mesh import mesh_tables, reference_load_effect, step_grid, stiffness_summary
from pgtcore.stiffness import (beam_compliance, load_direction, mesh_stiffness, pair_stiffness, thermal_deformation,
                               tian_body_compliance)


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


# --- The tooth models (docs/model.md, "Tooth models") ---------------------------------

E, NU, WIDTH = 206e3, 0.3, 30.0


def test_slicing_reproduces_tians_closed_form_for_a_tooth_rooted_at_the_base_circle():
    """The slicing code (profile geometry, force direction from the flank, energies per
    slice) against Tian / Yang-Lin's closed-form integrals, for external teeth of 27, 48
    and 123 teeth rooted at the base circle. Both are 48-point Gauss rules of the same
    smooth integrand (the roll angle maps linearly to Tian's alpha), so they agree to
    rounding, not to a quadrature error."""
    geo = table1_geometry()
    external_123 = Gear(123, 5.0, geo.ring.pressure_angle, 1.0, 1.25)
    for gear in (geo.sun, geo.planet, external_123):
        r = np.linspace(gear.base_radius + 0.2, gear.tip_radius, 9)
        tian = tian_body_compliance(gear, load_direction(gear, r), E, NU, WIDTH)
        sliced = beam_compliance(gear, r, E, NU, WIDTH, root_radius=gear.base_radius)
        np.testing.assert_allclose(sliced, tian, rtol=1e-12)


def _brute_force_beam(gear, r_c, n=20000):
    """Midpoint slices in radius from the profile's own half angle, with the load direction
    from the numerical flank normal: shares no parametrisation with beam_compliance."""
    def point(r):
        th = gear.tooth_half_angle(r)
        return np.array([r * np.cos(th), r * np.sin(th)])

    d = 1e-6
    tangent = point(r_c + d) - point(r_c - d)
    beta = np.arctan2(abs(tangent[1]), abs(tangent[0]))  # flank's angle to the centre line
    x_c, h_c = point(r_c)
    edges = np.linspace(r_c, gear.root_radius, n + 1)
    x, h = point(0.5 * (edges[1:] + edges[:-1]))
    dx = np.abs(np.diff(point(edges)[0]))
    m = np.cos(beta) * np.abs(x - x_c) - np.sin(beta) * h_c
    density = 3 * m**2 / (2 * E * WIDTH * h**3) + 1.2 * (1 + NU) * np.cos(beta) ** 2 / (E * WIDTH * h) + np.sin(beta) ** 2 / (2 * E * WIDTH * h)
    return (density * dx).sum(), beta


def test_internal_tooth_beam_against_brute_force_slices():
    ring = table1_geometry().ring
    for r_c in (ring.tip_radius + 0.1, ring.pitch_radius, ring.root_radius - 3.0):
        brute, beta = _brute_force_beam(ring, r_c)
        assert load_direction(ring, np.array([r_c]))[0] == pytest.approx(beta, abs=1e-8)
        # midpoint rule, 20000 slices over ~10 mm: relative error ~1e-8
        assert beam_compliance(ring, np.array([r_c]), E, NU, WIDTH)[0] == pytest.approx(brute, rel=1e-6)


def test_beams_start_at_their_own_root_circle():
    geo = table1_geometry()
    planet, ring = geo.planet, geo.ring
    r = np.array([planet.pitch_radius])
    # the 48-tooth planet's root lies above its base circle: a shorter, stiffer beam
    assert beam_compliance(planet, r, E, NU, WIDTH) < beam_compliance(planet, r, E, NU, WIDTH, root_radius=planet.base_radius)
    # the sun's root lies below: the radial flank from root to base circle adds compliance
    assert geo.sun.root_radius < geo.sun.base_radius
    rs = np.array([geo.sun.pitch_radius])
    assert beam_compliance(geo.sun, rs, E, NU, WIDTH) > beam_compliance(geo.sun, rs, E, NU, WIDTH, root_radius=geo.sun.base_radius)
    # a load at the root carries no beam energy
    near_root = beam_compliance(ring, np.array([ring.root_radius - 1e-3]), E, NU, WIDTH)[0]
    assert near_root < 1e-3 * beam_compliance(ring, np.array([ring.tip_radius]), E, NU, WIDTH)[0]


def test_internal_tooth_thickness_is_the_space_width_of_the_external_gear():
    """Independent textbook relations: external tooth thickness s(r) = r (pi/z + 2 inv(alpha)
    - 2 inv(alpha_r)); the internal tooth fills the external gear's space, 2 pi r / z - s(r)."""
    ring = table1_geometry().ring
    z, alpha = ring.teeth, ring.pressure_angle
    for r in (ring.tip_radius, 305.0, ring.pitch_radius, ring.root_radius):
        alpha_r = np.arccos(ring.base_radius / r)
        external = r * (np.pi / z + 2 * involute(alpha) - 2 * involute(alpha_r))
        assert ring.tooth_thickness(r) == pytest.approx(2 * np.pi * r / z - external, rel=1e-12)
    assert ring.tooth_thickness(ring.pitch_radius) == pytest.approx(np.pi * 5.0 / 2, rel=1e-12)
    assert ring.tooth_thickness(305.0) < ring.tooth_thickness(ring.root_radius)  # widens towards its root


def test_ring_thermal_growth_uses_the_internal_tooth_thickness():
    ring = table1_geometry().ring
    r = np.array([303.0, 305.0, 309.0])
    own = thermal_deformation(ring, r, 11.5e-6, 5.0, 20.0, own_thickness=True)
    equivalent = thermal_deformation(ring, r, 11.5e-6, 5.0, 20.0)
    # only the half-thickness term differs: 1/2 (S_int - S_ext) gamma T(R) cos(alpha_R)
    rise = 5.0 + 15.0 * np.log(r / ring.root_radius) / np.log(ring.tip_radius / ring.root_radius)
    s_ext = 2 * r * ring.half_angle_at(r)
    expected = 0.5 * (ring.tooth_thickness(r) - s_ext) * 11.5e-6 * rise * (ring.base_radius / r)
    np.testing.assert_allclose(own - equivalent, expected, rtol=1e-9)
    # the internal tooth is thinner than the external one inside the pitch circle (towards
    # its tip) and thicker outside it (towards its root)
    assert np.array_equal(own < equivalent, r < ring.pitch_radius)


def test_internal_mesh_is_stiffer_than_the_external_one():
    """Potential-energy results for internal pairs (e.g. Chen & Shao 2013) come out stiffer
    than the external pair of the same train: the internal tooth widens towards a root that
    lies outside the pitch circle. The external-equivalent model inverted that."""
    for temperature in (False, True):
        new = stiffness_summary(Params(temperature_effect=temperature))
        old = stiffness_summary(Params(temperature_effect=temperature, ring_tooth="external-equivalent"))
        assert 1.05 < new["k_rp"] / new["k_sp"] < 1.6
        assert old["k_rp"] / old["k_sp"] < 0.85
        for s in (new, old):
            assert 14.0 < s["k_sp"] / WIDTH / 1e3 < 26.0  # ISO 6336-1 order, N/(mm um)
            assert 1.3 < s["double_single_sun"] < 2.0 and 1.3 < s["double_single_ring"] < 2.0


def test_external_equivalent_reproduces_the_earlier_tables():
    """Regression pin: means of the tables built before the internal tooth model (commit
    8cb1ec8, Table 1, temperature on); "external-equivalent" must reproduce them (the whole
    tables were compared at that commit too) to 2 ulp: the pin was taken on an AVX-512 host,
    and numpy's reductions sum in an order set by the host's vector width (an AVX2 host gives
    543776.0277830604, 1 ulp = 2.1e-16 relative)."""
    tables = mesh_tables(Params(ring_tooth="external-equivalent"))
    assert tables.mean_sun_stiffness == pytest.approx(543776.0277830603, rel=5e-16, abs=0)
    assert tables.mean_ring_stiffness == pytest.approx(421268.3223829954, rel=5e-16, abs=0)


def test_ring_mesh_stiffness_sun_copies_the_sun_waveform_in_time():
    t = np.linspace(0.0, 1.0, 1001)[:-1]  # period fractions
    for extra in ({}, {"sun_mesh_phases": (0.1, 0.4, 0.7), "ring_mesh_phase": 0.37}):
        p = Params(ring_mesh_stiffness="sun", **extra)
        tables = mesh_tables(p)
        k_s = tables.evaluate(0, 0, t + tables.sun_phases[0])
        k_r = tables.evaluate(1, 0, t + tables.ring_phases[0])
        assert np.max(np.abs(k_r - k_s)) < 1e-12  # planet 1: the same function of time
        own = mesh_tables(Params(**extra))
        # load sharing and friction of the ring mesh keep the ring geometry (refits of the
        # same smooth functions on sub-pieces: equal to the fit error, ~1e-10)
        for f in (1, 2):
            np.testing.assert_allclose(tables.evaluate(1, f, t), own.evaluate(1, f, t), atol=1e-8)
        # every RK4 step stays inside one smooth piece of every mesh
        grid = step_grid(tables, 256)
        offsets = np.concatenate([tables.sun_phases, tables.ring_phases])
        types = [0] * p.n_planets + [1] * p.n_planets
        for edge in (grid.tau0 + 1e-12, grid.tau0 + grid.dtau - 1e-12):
            phase = edge[:, None] + offsets[None, :] - grid.wrap
            for m, ty in enumerate(types):
                b = tables.breaks[ty, : tables.n_pieces[ty] + 1]
                assert np.array_equal(np.searchsorted(b, phase[:, m], side="right") - 1, grid.piece[:, m])


def test_new_options_are_part_of_the_stiffness_key():
    base = Params()
    for changes in ({"ring_tooth": "external-equivalent"}, {"ring_mesh_stiffness": "sun"}):
        other = base.replace(**changes)
        assert other.stiffness_key() != base.stiffness_key()
        assert mesh_tables(other) is not mesh_tables(base)


def test_reference_load_scales_the_temperature_stiffness_only():
    rows = reference_load_effect(Params(), loads=(100.0, 300.0, 1000.0, 1e9))
    k_sp = [row["k_sp"] for row in rows]
    # k_t = F_ref / delta in series: a larger reference load stiffens towards "off"
    assert k_sp[0] < k_sp[1] < k_sp[2] < k_sp[3]
    off = rows[-1]
    assert off["reference_line_load"] is None
    for key in ("k_sp", "k_rp", "k_r_mean"):
        assert rows[3][key] == pytest.approx(off[key], rel=1e-6)  # F_ref -> infinity: no effect
