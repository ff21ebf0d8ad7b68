"""The typed parameter set of the dimensionless PGT model (Table 1 defaults)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from .errors import FieldError

STIFFNESS_MODELS = ("analytic", "rectangular", "harmonic")
RING_TOOTH_MODELS = ("internal", "external-equivalent")  # the analytic tooth model (docs/model.md)
RING_MESH_STIFFNESS = ("own", "sun")  # sun: the literal Eq. (26) reading K_r(t) = K_s(t)


class ParameterError(FieldError):
    """An invalid model parameter; `field` names the offending field (a Params field name)."""

    def __init__(self, field_name: str, message: str, requirement: str | None = None) -> None:
        super().__init__(field_name, message, requirement=requirement)


@dataclass(frozen=True)
class Params:
    """All inputs of the model. Dimensionless unless a unit is given.

    Dynamics (Eq. 18, 24, 25, Table 1): `omega` mesh frequency, `eps1`/`eps2` transmission
    error amplitudes, `F1`/`F2` load factors, `zeta_s`/`zeta_r` mesh damping, `D1`/`D2`
    half backlash, `mu_s`/`mu_r` friction coefficients, `o_s`/`o_p`/`o_c` mass ratios.
    Geometry (Table 1): teeth, module [mm], pressure angle [deg], addendum/dedendum
    coefficients, Young's modulus [GPa], Poisson's ratio, face width [mm].
    """

    omega: float = 2.7
    eps1: float = 0.005
    eps2: float = 0.005
    F1: float = 0.18
    F2: float = 0.18
    zeta_s: float = 0.06
    zeta_r: float = 0.06
    D1: float = 1.0
    D2: float = 1.0
    mu_s: float = 0.02
    mu_r: float = 0.02
    o_s: float = 0.8
    o_p: float = 0.65
    o_c: float = 0.9
    n_planets: int = 3

    z_sun: int = 27
    z_planet: int = 48
    z_ring: int = 123
    module: float = 5.0
    pressure_angle_deg: float = 20.0
    addendum_coef: float = 1.0
    dedendum_coef: float = 1.25
    youngs_modulus_gpa: float = 206.0
    poisson: float = 0.3
    face_width: float = 30.0
    bore_ratio: float = 0.5  # shaft bore radius / root radius, for the fillet foundation (Sainsot)

    stiffness: str = "analytic"
    # "internal": teeth rooted at their own root circles, the ring tooth with its internal
    # involute profile; "external-equivalent": the earlier model (ring = external 123-tooth
    # gear, Tian's integrals from the base circle), kept bit for bit.
    ring_tooth: str = "internal"
    # "own": the planet-ring mesh stiffness from its own geometry; "sun": k_r(t) = k_s(t) of
    # planet 1 at every t (Eq. 26 read literally); load sharing and friction keep the ring's.
    ring_mesh_stiffness: str = "own"
    stiffness_ratio: float = 1.5  # rectangular: double/single-tooth stiffness
    harmonic_amplitude: float = 0.2  # harmonic: a
    ring_stiffness_ratio: float = 1.0  # rectangular, harmonic: mean k_r / mean k_s
    ring_mesh_phase: float | None = None  # gamma_rs in mesh cycles; None: from geometry
    sun_mesh_phases: tuple[float, ...] | None = None  # per planet; None: Parker & Lin
    ring_mesh_phases: tuple[float, ...] | None = None  # per planet, added to ring_mesh_phase

    temperature_effect: bool = True
    thermal_expansion: float = 11.5e-6  # gamma [1/K], steel
    body_temperature_rise: float = 5.0  # T at the root circle minus T0 [K]
    tip_temperature_rise: float = 20.0  # T at the tip circle minus T0 [K]
    reference_line_load: float = 300.0  # nominal normal mesh force per face width [N/mm]

    sun_carrier_inertia_ratio: float = 0.007  # I_s / I_cm, weights g_s (Eq. 17)

    def __post_init__(self) -> None:
        _validate(self)

    def replace(self, **changes: Any) -> "Params":
        return dataclasses.replace(self, **changes)

    def stiffness_key(self) -> tuple:
        """The fields the mesh tables depend on; scans over anything else reuse them."""
        names = [f.name for f in dataclasses.fields(self) if f.name not in _DYNAMIC_FIELDS]
        return tuple(getattr(self, n) for n in names)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_DYNAMIC_FIELDS = frozenset(
    "omega eps1 eps2 F1 F2 zeta_s zeta_r D1 D2 mu_s mu_r o_s o_p o_c".split()
)


def _validate(p: Params) -> None:
    for f in dataclasses.fields(p):
        value = getattr(p, f.name)
        if isinstance(value, bool) or value is None or isinstance(value, str):
            continue
        values = value if isinstance(value, tuple) else (value,)
        for v in values:
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ParameterError(f.name, f"must be a finite number, got {v!r}")

    def need(name: str, ok: bool, what: str) -> None:
        if not ok:
            raise ParameterError(name, f"{what}, got {getattr(p, name)!r}", requirement=what)

    need("omega", p.omega > 0, "mesh frequency must be > 0")
    for name in ("eps1", "eps2"):  # an amplitude: a negative one is the positive one half a period later
        need(name, getattr(p, name) >= 0, "transmission error amplitude must be >= 0")
    for name in ("zeta_s", "zeta_r"):
        need(name, getattr(p, name) >= 0, "damping must be >= 0")
    for name in ("D1", "D2"):
        need(name, getattr(p, name) >= 0, "backlash must be >= 0")
    for name in ("mu_s", "mu_r"):
        need(name, 0 <= getattr(p, name) < 1, "friction coefficient must be in [0, 1)")
    for name in ("o_s", "o_p", "o_c"):
        need(name, getattr(p, name) > 0, "mass ratio must be > 0")
    need("n_planets", isinstance(p.n_planets, int) and 1 <= p.n_planets <= 12, "must be an integer in [1, 12]")
    for name in ("z_sun", "z_planet", "z_ring"):
        need(name, isinstance(getattr(p, name), int) and getattr(p, name) >= 8, "tooth count must be an integer >= 8")
    need("z_ring", p.z_ring == p.z_sun + 2 * p.z_planet, "must equal z_sun + 2 z_planet (coaxial, unshifted gears)")
    need("module", p.module > 0, "must be > 0")
    need("pressure_angle_deg", 10 <= p.pressure_angle_deg <= 30, "must be in [10, 30] degrees")
    need("addendum_coef", 0 < p.addendum_coef <= 1.5, "must be in (0, 1.5]")
    need("dedendum_coef", p.dedendum_coef > p.addendum_coef, "must exceed addendum_coef")
    need("youngs_modulus_gpa", p.youngs_modulus_gpa > 0, "must be > 0")
    need("poisson", 0 <= p.poisson < 0.5, "must be in [0, 0.5)")
    need("face_width", p.face_width > 0, "must be > 0")
    need("bore_ratio", 0 < p.bore_ratio < 1, "must be in (0, 1)")
    need("stiffness", p.stiffness in STIFFNESS_MODELS, f"must be one of {STIFFNESS_MODELS}")
    need("stiffness_ratio", p.stiffness_ratio > 0, "must be > 0")
    need("harmonic_amplitude", 0 <= p.harmonic_amplitude < 1, "must be in [0, 1)")
    need("ring_stiffness_ratio", p.ring_stiffness_ratio > 0, "must be > 0")
    need("ring_tooth", p.ring_tooth in RING_TOOTH_MODELS, f"must be one of {RING_TOOTH_MODELS}")
    need("ring_mesh_stiffness", p.ring_mesh_stiffness in RING_MESH_STIFFNESS, f"must be one of {RING_MESH_STIFFNESS}")
    need("ring_stiffness_ratio", p.ring_mesh_stiffness == "own" or p.ring_stiffness_ratio == 1.0,
         "must be 1 with ring_mesh_stiffness='sun' (k_r = k_s at every t)")
    for name in ("sun_mesh_phases", "ring_mesh_phases"):
        phases = getattr(p, name)
        need(name, phases is None or len(phases) == p.n_planets, "must have one phase per planet")
    for name in ("thermal_expansion", "body_temperature_rise", "tip_temperature_rise", "reference_line_load"):
        need(name, getattr(p, name) >= 0, "must be >= 0")
    need("reference_line_load", p.reference_line_load > 0 or not p.temperature_effect, "must be > 0 with the temperature effect on")
    need("sun_carrier_inertia_ratio", p.sun_carrier_inertia_ratio >= 0, "must be >= 0")

    from .geometry import train_geometry  # geometry needs validated teeth

    geo = train_geometry(p.z_sun, p.z_planet, p.z_ring, p.module, p.pressure_angle_deg, p.addendum_coef, p.dedendum_coef)
    for name, pair in (("sun-planet", geo.sun_planet), ("planet-ring", geo.planet_ring)):
        if not 1.0 < pair.contact_ratio < 2.0:
            raise ParameterError(
                "addendum_coef",
                f"the {name} contact ratio is {pair.contact_ratio:.4f}; the model needs it in (1, 2)",
            )
