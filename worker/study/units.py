"""Physical units of the dimensionless model: the parameters a spec's `physical:` section
derives, the unit and factor of every quantity a figure or export shows, and the unit and
one-line description of every model parameter (GET /parameters).

The model (the paper's Sect. 2.4, docs/model.md) is dimensionless in t = w_n tau with
w_n^2 = k_sp / m_eq, and x = X / D0. So D0 and w_n fix every unit:
displacement X = x D0; velocity V = v D0 w_n; time tau = t / w_n; mesh frequency
f_mesh = omega w_n / 2 pi; transmission-error amplitude eps D0; load F k_sp D0 (needs k_sp);
backlash D D0. With the ring fixed, the sun's speed n (rpm) meshes at
f_mesh = z_s z_r / (z_s + z_r) n / 60."""

from __future__ import annotations

import math

import pgtcore
from api.spec import PhysicalSpec, StudySpec

# quantity kind -> (dimensionless label, physical unit): x, v of a state coordinate, t, f
STATE_KINDS = {"x_": ("/ D0", "um"), "v_": ("/ (D0 w_n)", "mm/s")}


def mesh_per_rev(p: pgtcore.Params) -> float:
    """Mesh cycles per revolution of the sun relative to the fixed ring: z_s z_r / (z_s + z_r)."""
    return p.z_sun * p.z_ring / (p.z_sun + p.z_ring)


def sun_base_radius_m(p: pgtcore.Params) -> float:
    return p.z_sun * p.module * math.cos(math.radians(p.pressure_angle_deg)) / 2 / 1000


def derived_params(phys: PhysicalSpec | None, geometry: pgtcore.Params) -> dict[str, float]:
    """The dimensionless parameters the physical section sets (omega, F1/F2, D1/D2)."""
    if phys is None:
        return {}
    out: dict[str, float] = {}
    w_n = phys.omega_n
    if phys.input_speed_rpm is not None:
        f_mesh = mesh_per_rev(geometry) * phys.input_speed_rpm / 60
        out["omega"] = 2 * math.pi * f_mesh / w_n
    load = phys.load_N
    if phys.input_torque_Nm is not None:
        load = phys.input_torque_Nm / (sun_base_radius_m(geometry) * geometry.n_planets)
    if load is not None:
        assert phys.mesh_stiffness_N_per_um is not None  # validated with the load
        out["F1"] = out["F2"] = load / (phys.mesh_stiffness_N_per_um * phys.D0_um)  # N / (N/um * um)
    if phys.backlash_um is not None:
        out["D1"] = out["D2"] = phys.backlash_um / phys.D0_um
    return out


def derived_fields(phys: PhysicalSpec | None) -> dict[str, str]:
    """Derived parameter -> the physical field it comes from (for errors naming the field)."""
    if phys is None:
        return {}
    out = {}
    if phys.input_speed_rpm is not None:
        out["omega"] = "physical.input_speed_rpm"
    for name in ("load_N", "input_torque_Nm"):
        if getattr(phys, name) is not None:
            out.update({"F1": f"physical.{name}", "F2": f"physical.{name}"})
    if phys.backlash_um is not None:
        out.update({"D1": "physical.backlash_um", "D2": "physical.backlash_um"})
    return out


def _family(name: str) -> str:
    return name.rstrip("12") if name in ("eps1", "eps2", "F1", "F2", "D1", "D2") else name


# parameter -> (dimensionless label, physical unit or "", factor key): the scan axis and params
PARAMETER_LABELS = {"omega": ("omega = w_mesh / w_n", "Hz", "f_mesh"), "eps": ("eps (TE amplitude / D0)", "um", "D0"),
                    "F": ("F = load / (k_sp D0)", "N", "load"), "D": ("D = half backlash / D0", "um", "D0")}


def axis(spec: StudySpec | dict, quantity: str, physical: bool = True, omega: float | None = None
         ) -> tuple[str, float]:
    """(label, factor) of a quantity on a figure's axis: a state coordinate (x_s1, v_r2, ...),
    the scanned parameter, t (time) or f (frequency, of a series at mesh frequency `omega`).
    In physical units where the spec's physical section allows it and `physical`, else
    dimensionless with the scale named (x_s1 / D0)."""
    spec = spec if isinstance(spec, StudySpec) else StudySpec.model_validate(spec)
    phys = spec.physical if physical else None
    for prefix, (dimless, unit) in STATE_KINDS.items():
        if quantity.startswith(prefix) and quantity[3:].isdigit():
            if phys is None:
                return f"{quantity} {dimless}", 1.0
            factor = phys.D0_um if prefix == "x_" else phys.D0_um * 1e-3 * phys.omega_n
            return f"{quantity.upper()[0]}{quantity[1:]} ({unit})", factor
    if quantity == "t":
        return ("t = w_n tau", 1.0) if phys is None else ("tau (ms)", 1e3 / phys.omega_n)
    if quantity == "f":
        if phys is None or omega is None:
            return "f / f_mesh", 1.0
        return "f (Hz)", omega * phys.omega_n / (2 * math.pi)
    family = _family(quantity)
    if family in PARAMETER_LABELS:
        dimless, unit, key = PARAMETER_LABELS[family]
        label = dimless.replace(family, quantity, 1) if family != quantity else dimless
        if phys is not None:
            if key == "f_mesh":
                return "f_mesh = omega w_n / 2 pi (Hz)", phys.omega_n / (2 * math.pi)
            if key == "D0":
                return f"{quantity} x D0 (um)", phys.D0_um
            if key == "load" and phys.mesh_stiffness_N_per_um is not None:
                return f"{quantity} x k_sp D0: mean mesh load (N)", phys.mesh_stiffness_N_per_um * phys.D0_um
        return label, 1.0
    return quantity, 1.0


def speed_rpm(spec: StudySpec, omega: float) -> float | None:
    """The sun's speed (rpm, ring fixed) at dimensionless mesh frequency omega, where the
    spec has a time scale."""
    if spec.physical is None:
        return None
    return omega * spec.physical.omega_n / (2 * math.pi) / mesh_per_rev(geometry(spec)) * 60


def geometry(spec: StudySpec) -> pgtcore.Params:
    """The gears of a spec: its model's preset with its parameters (a Study's base without
    what the physical section derives from them: omega, the loads, the backlashes)."""
    return pgtcore.Params(**{**pgtcore.preset_fields(spec.model), **spec.params})


# every model parameter: (unit, one-line description); units of the dimensionless model are
# "1" (a pure number) or the scale they are in (D0, w_n); geometry in its own units
PARAMETER_DOCS: dict[str, tuple[str, str]] = {
    "omega": ("w_n", "mesh frequency w_mesh / w_n (Eq. 18); with physical units f_mesh = omega w_n / 2 pi"),
    "eps1": ("D0", "amplitude of the sun-planet transmission error, e_sp = eps1 D0 cos(omega t)"),
    "eps2": ("D0", "amplitude of the planet-ring transmission error"),
    "F1": ("k_sp D0", "mean load of the sun-planet mesh, F1 = load / (k_sp D0)"),
    "F2": ("k_sp D0", "mean load of the planet-ring mesh"),
    "zeta_s": ("1", "damping ratio of the sun-planet mesh, c_s / (m_eq w_n)"),
    "zeta_r": ("1", "damping ratio of the planet-ring mesh"),
    "D1": ("D0", "half backlash of the sun-planet mesh, D_s / D0"),
    "D2": ("D0", "half backlash of the planet-ring mesh, D_r / D0"),
    "mu_s": ("1", "friction coefficient of the sun-planet mesh"),
    "mu_r": ("1", "friction coefficient of the planet-ring mesh"),
    "o_s": ("1", "mass ratio m_eq / m_sc of the sun"),
    "o_p": ("1", "mass ratio m_eq / m_p of a planet"),
    "o_c": ("1", "mass ratio m_eq / m_cm of the carrier"),
    "n_planets": ("1", "number of planets"),
    "z_sun": ("1", "teeth of the sun"),
    "z_planet": ("1", "teeth of a planet"),
    "z_ring": ("1", "teeth of the ring (z_sun + 2 z_planet)"),
    "module": ("mm", "normal module of the gears"),
    "pressure_angle_deg": ("deg", "pressure angle"),
    "addendum_coef": ("1", "addendum coefficient (addendum / module)"),
    "dedendum_coef": ("1", "dedendum coefficient (dedendum / module)"),
    "youngs_modulus_gpa": ("GPa", "Young's modulus of the gear steel"),
    "poisson": ("1", "Poisson's ratio"),
    "face_width": ("mm", "face width of the gears"),
    "bore_ratio": ("1", "shaft bore radius / root radius (fillet foundation, Sainsot)"),
    "stiffness": ("", "mesh stiffness model: analytic (tooth geometry), rectangular or harmonic"),
    "ring_tooth": ("", "ring tooth model: internal (own involute) or external-equivalent (the earlier model)"),
    "ring_mesh_stiffness": ("", "planet-ring stiffness: own geometry, or sun (k_r = k_s, Eq. 26 read literally)"),
    "stiffness_ratio": ("1", "rectangular model: double- / single-tooth stiffness"),
    "harmonic_amplitude": ("1", "harmonic model: relative amplitude a of the stiffness"),
    "ring_stiffness_ratio": ("1", "rectangular, harmonic: mean k_r / mean k_s"),
    "ring_mesh_phase": ("mesh cycle", "phase gamma_rs of the ring mesh (None: from the geometry)"),
    "temperature_effect": ("", "whether the teeth's thermal expansion changes the stiffness"),
    "thermal_expansion": ("1/K", "thermal expansion coefficient gamma of the steel"),
    "body_temperature_rise": ("K", "temperature at the root circle minus the reference T0"),
    "tip_temperature_rise": ("K", "temperature at the tip circle minus T0"),
    "reference_line_load": ("N/mm", "nominal normal mesh force per face width (contact deflection)"),
    "sun_carrier_inertia_ratio": ("1", "I_s / I_cm, weights g_s (Eq. 17)"),
}


def parameter_doc(name: str) -> tuple[str, str]:
    return PARAMETER_DOCS.get(name, ("", ""))


DERIVES = {"input_speed_rpm": ["omega"], "load_N": ["F1", "F2"], "input_torque_Nm": ["F1", "F2"],
           "backlash_um": ["D1", "D2"]}


def physical_table() -> list[dict]:
    """The fields of the physical section: name, unit (from the name's suffix), description
    and the parameters each derives (GET /parameters)."""
    rows = []
    for name, field in PhysicalSpec.model_fields.items():
        unit = {"_N_per_um": "N/um", "_um": "um", "_hz": "Hz", "_kg": "kg", "_rpm": "rpm", "_N": "N", "_Nm": "N m"}
        suffix = next((u for s, u in unit.items() if name.endswith(s)), "")
        rows.append({"name": name, "unit": suffix, "description": field.description or "",
                     "derives": DERIVES.get(name, [])})
    return rows
