"""Involute geometry of the sun-planet (external) and planet-ring (internal) pairs.

Lengths are in millimetres, angles in radians. Positions on a line of action are
measured from the entry point of the active path ("xi", 0 .. contact_ratio * base_pitch);
a tooth pair enters at xi = 0 and leaves at xi = contact_ratio * base_pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import portable


def involute(angle: float | np.ndarray) -> float | np.ndarray:
    return portable.tan(angle) - angle


@dataclass(frozen=True)
class Gear:
    """One standard (unshifted) spur gear; `internal` for the ring."""

    teeth: int
    module: float
    pressure_angle: float
    addendum_coef: float
    dedendum_coef: float
    internal: bool = False

    @property
    def pitch_radius(self) -> float:
        return 0.5 * self.teeth * self.module

    @property
    def base_radius(self) -> float:
        return self.pitch_radius * math.cos(self.pressure_angle)

    @property
    def tip_radius(self) -> float:
        sign = -1.0 if self.internal else 1.0
        return self.pitch_radius + sign * self.addendum_coef * self.module

    @property
    def root_radius(self) -> float:
        sign = 1.0 if self.internal else -1.0
        return self.pitch_radius + sign * self.dedendum_coef * self.module

    @property
    def base_half_angle(self) -> float:
        """Half the tooth angle at the base circle of the external tooth (alpha_2 of Tian)."""
        return math.pi / (2 * self.teeth) + float(involute(self.pressure_angle))

    def half_angle_at(self, radius: float | np.ndarray) -> float | np.ndarray:
        """Half tooth angle at `radius` of the EXTERNAL tooth of this tooth count (also for
        the ring: the "external-equivalent" model); radial flank below the base circle."""
        r = np.maximum(radius, self.base_radius)
        return self.base_half_angle - involute(portable.arccos(self.base_radius / r))

    @property
    def internal_base_half_angle(self) -> float:
        """beta_2 = pi/(2z) - inv(alpha): the internal tooth's half angle extrapolated to the
        base circle (its flanks are involutes of the base circle, the material outside)."""
        return math.pi / (2 * self.teeth) - float(involute(self.pressure_angle))

    def tooth_half_angle(self, radius: float | np.ndarray) -> float | np.ndarray:
        """Half angle of this gear's own tooth at `radius`. External: pi/(2z) + inv(alpha)
        - inv(alpha_r) (radial flank below the base circle). Internal: the ring tooth fills
        the space of the external gear of equal tooth count, whose half space angle is
        pi/z minus the external half tooth angle: pi/(2z) - inv(alpha) + inv(alpha_r)."""
        if not self.internal:
            return self.half_angle_at(radius)
        r = np.maximum(radius, self.base_radius)
        return self.internal_base_half_angle + involute(portable.arccos(self.base_radius / r))

    def tooth_thickness(self, radius: float | np.ndarray) -> float | np.ndarray:
        """Arc tooth thickness of this gear's own tooth at `radius` [mm]."""
        return 2.0 * np.asarray(radius, dtype=float) * self.tooth_half_angle(radius)


@dataclass(frozen=True)
class PairGeometry:
    """Active line of action of one gear pair, member 1 is the one whose tangent point
    is the origin of `arm_1` (sun for the external pair, planet for the internal one)."""

    base_pitch: float
    contact_ratio: float
    pitch_xi: float  # xi of the pitch point
    arm_1_at_entry: float  # distance of the entry point from member 1's base tangent point
    arm_2_at_entry: float  # same for member 2 (ring for the internal pair, planet for external)
    arm_2_slope: float  # d(arm_2)/d(xi): -1 external (tangent points on opposite sides), +1 internal

    def arms(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.arm_1_at_entry + xi, self.arm_2_at_entry + self.arm_2_slope * xi

    @property
    def path_length(self) -> float:
        return self.contact_ratio * self.base_pitch


@dataclass(frozen=True)
class TrainGeometry:
    sun: Gear
    planet: Gear
    ring: Gear
    sun_planet: PairGeometry  # member 1 = sun, member 2 = planet
    planet_ring: PairGeometry  # member 1 = planet, member 2 = ring
    carrier_base_radius: float  # R_cb = center distance * cos(alpha) = R_sb + R_pb
    ring_sun_phase: float  # gamma_rs: ring-mesh phase minus sun-mesh phase of the same planet


def train_geometry(
    z_sun: int,
    z_planet: int,
    z_ring: int,
    module: float,
    pressure_angle_deg: float,
    addendum_coef: float,
    dedendum_coef: float,
) -> TrainGeometry:
    alpha = math.radians(pressure_angle_deg)
    kw = dict(module=module, pressure_angle=alpha, addendum_coef=addendum_coef, dedendum_coef=dedendum_coef)
    sun, planet = Gear(z_sun, **kw), Gear(z_planet, **kw)
    ring = Gear(z_ring, internal=True, **kw)
    base_pitch = math.pi * module * math.cos(alpha)
    center = sun.pitch_radius + planet.pitch_radius
    tan_a = math.tan(alpha)

    # External pair, the sun drives: contact enters at the planet tip, leaves at the sun tip.
    planet_tip_run = math.sqrt(planet.tip_radius**2 - planet.base_radius**2)
    sun_tip_run = math.sqrt(sun.tip_radius**2 - sun.base_radius**2)
    tangent_span = center * math.sin(alpha)  # T_s T_p
    sun_entry = tangent_span - planet_tip_run
    sun_planet = PairGeometry(
        base_pitch=base_pitch,
        contact_ratio=(sun_tip_run - sun_entry) / base_pitch,
        pitch_xi=sun.base_radius * tan_a - sun_entry,
        arm_1_at_entry=sun_entry,
        arm_2_at_entry=planet_tip_run,
        arm_2_slope=-1.0,
    )

    # Internal pair, the planet drives in the carrier frame: contact enters at the ring tip
    # and leaves at the planet tip. Tangent points lie on one side: T_r - T_p - P.
    ring_tip_run = math.sqrt(ring.tip_radius**2 - ring.base_radius**2)
    ring_tangent_offset = (ring.base_radius - planet.base_radius) * tan_a  # T_r T_p
    planet_entry = ring_tip_run - ring_tangent_offset
    planet_ring = PairGeometry(
        base_pitch=base_pitch,
        contact_ratio=(planet_tip_run - planet_entry) / base_pitch,
        pitch_xi=planet.base_radius * tan_a - planet_entry,
        arm_1_at_entry=planet_entry,
        arm_2_at_entry=ring_tip_run,
        arm_2_slope=1.0,
    )

    # Relative phase of the two meshes of one planet: they use opposite flanks of the
    # planet teeth at diametrically opposite points (derivation in docs/model.md).
    approach_ring = planet_ring.pitch_xi
    approach_sun = sun_planet.pitch_xi
    ring_sun_phase = ((approach_ring - approach_sun) / base_pitch + 0.5 * (1 - z_planet)) % 1.0

    return TrainGeometry(
        sun=sun,
        planet=planet,
        ring=ring,
        sun_planet=sun_planet,
        planet_ring=planet_ring,
        carrier_base_radius=sun.base_radius + planet.base_radius,
        ring_sun_phase=ring_sun_phase,
    )


def planet_mesh_phases(z_sun: int, z_ring: int, n_planets: int) -> tuple[np.ndarray, np.ndarray]:
    """Parker & Lin (2004) phases of planet n's sun and ring meshes relative to planet 1,
    for equally spaced planets: gamma_sn = z_s psi_n / 2pi, gamma_rn = -z_r psi_n / 2pi."""
    psi = 2 * np.pi * np.arange(n_planets) / n_planets
    sun = np.mod(z_sun * psi / (2 * np.pi), 1.0)
    ring = np.mod(-z_ring * psi / (2 * np.pi), 1.0)
    # 27/3 and 123/3 are integers: keep exact zeros instead of 1 - 1e-16.
    sun[np.isclose(sun, 1.0) | np.isclose(sun, 0.0)] = 0.0
    ring[np.isclose(ring, 1.0) | np.isclose(ring, 0.0)] = 0.0
    return sun, ring
