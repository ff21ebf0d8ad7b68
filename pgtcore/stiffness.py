"""Tooth-pair stiffness by the potential energy method, with temperature stiffness.

Two tooth models (Params.ring_tooth, docs/model.md):

* "internal" (default): every tooth is a cantilever from its own root circle, sliced
  perpendicular to its centre line over its true half-thickness profile (involute flanks,
  external or internal; the sun's radial flank between its root and base circles), with
  bending, shear and axial compression energies integrated numerically; fillet foundation
  by Sainsot et al. (2004, Eq. 31) at the tooth's own root.
* "external-equivalent": the closed-form Tian / Yang-Lin integrals (Eqs. 28-30) for a tooth
  rooted at the base circle, the ring treated as the external tooth of equal tooth count.

Temperature stiffness of Eqs. (32)-(36) as documented in docs/model.md. Units: N, mm;
stiffness in N/mm.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from . import portable
from .geometry import Gear, PairGeometry, TrainGeometry
from .params import RING_TOOTH_MODELS

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(48)

# Sainsot et al. (2004) fits X* = A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f + E h_f + F
_SAINSOT = {
    "L": (-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045),
    "M": (60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086),
    "P": (-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236),
    "Q": (-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904),
}


def _sainsot(name: str, h_f: float, theta_f: float) -> float:
    a, b, c, d, e, f = _SAINSOT[name]
    return a / theta_f**2 + b * h_f**2 + c * h_f / theta_f + d / theta_f + e * h_f + f


def tian_body_compliance(gear: Gear, alpha1: np.ndarray, E: float, nu: float, width: float) -> np.ndarray:
    """Bending + shear + axial compression compliance [mm/N] of one external tooth rooted at
    its base circle, loaded at `alpha1` (angle between the force and the normal to the tooth
    centre line, Tian's alpha_1 = roll angle - alpha_2): the closed-form integrands of
    Eqs. (28)-(30) over the involute parameter."""
    a2 = gear.base_half_angle
    alpha1 = np.atleast_1d(np.asarray(alpha1, dtype=float))
    lo = -alpha1[:, None]
    half = 0.5 * (a2 - lo)
    a = lo + half * (_GAUSS_X[None, :] + 1.0)  # quadrature nodes in [-alpha1, alpha2]
    w = half * _GAUSS_W[None, :]
    c1 = np.cos(alpha1)[:, None]
    s1 = np.sin(alpha1)[:, None]
    arm = a2 - a
    den = np.sin(a) + arm * np.cos(a)
    bending = 3.0 * (1.0 + c1 * (arm * np.sin(a) - np.cos(a))) ** 2 * arm * np.cos(a) / (2.0 * E * width * portable.cube(den))
    shear = 1.2 * (1.0 + nu) * arm * np.cos(a) * c1**2 / (E * width * den)
    axial = arm * np.cos(a) * s1**2 / (2.0 * E * width * den)
    return ((bending + shear + axial) * w).sum(axis=1)


def _foundation(angle: np.ndarray, ratio: np.ndarray, h_f: float, theta_f: float, E: float, width: float) -> np.ndarray:
    """Sainsot et al. (2004), Eq. (31): fillet-foundation compliance [mm/N] for a load at
    `angle` to the normal of the tooth centre line, `ratio` = u_f / S_f."""
    return np.cos(angle) ** 2 / (E * width) * (
        _sainsot("L", h_f, theta_f) * ratio**2
        + _sainsot("M", h_f, theta_f) * ratio
        + _sainsot("P", h_f, theta_f) * (1.0 + _sainsot("Q", h_f, theta_f) * portable.tan(angle) ** 2)
    )


def _external_equivalent_fillet(gear: Gear, alpha1: np.ndarray, E: float, width: float, bore_ratio: float) -> np.ndarray:
    root = gear.pitch_radius - gear.dedendum_coef * gear.module  # the external-equivalent tooth
    theta_f = float(gear.half_angle_at(root))
    s_f = 2.0 * root * theta_f
    h_f = 1.0 / bore_ratio  # r_f / r_int
    u_f = gear.base_radius / np.cos(alpha1) - root * math.cos(theta_f)
    return _foundation(alpha1, u_f / s_f, h_f, theta_f, E, width)


def tooth_compliance(gear: Gear, alpha1: np.ndarray, E: float, nu: float, width: float, bore_ratio: float) -> np.ndarray:
    """The "external-equivalent" tooth: Tian's body compliance plus the Sainsot fillet
    foundation at the external root circle [mm/N], for an external tooth (or the ring read
    as one) loaded at `alpha1`."""
    alpha1 = np.atleast_1d(np.asarray(alpha1, dtype=float))
    return tian_body_compliance(gear, alpha1, E, nu, width) + _external_equivalent_fillet(gear, alpha1, E, width, bore_ratio)


def _gauss_nodes(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [lo_i, hi_i] for every row i."""
    half = 0.5 * (hi - lo)[:, None]
    return lo[:, None] + half * (_GAUSS_X[None, :] + 1.0), half * _GAUSS_W[None, :]


def load_direction(gear: Gear, contact_radius: np.ndarray) -> np.ndarray:
    """Angle beta [rad] between the contact force on the tooth and the normal to its centre
    line; the force component along the centre line, F sin(beta), pushes towards the root.
    External tooth: Tian's alpha_1 = alpha_r - theta(r) = tan(alpha_r) - alpha_2. Internal:
    the force points away from the ring's base tangent point, radially outwards, and the
    centre line lies on the other side of the radius: beta = alpha_r + theta(r)
    = tan(alpha_r) + beta_2."""
    roll = np.sqrt(np.maximum((np.asarray(contact_radius, dtype=float) / gear.base_radius) ** 2 - 1.0, 0.0))
    if gear.internal:
        return roll + gear.internal_base_half_angle
    return roll - gear.base_half_angle


def beam_compliance(
    gear: Gear,
    contact_radius: np.ndarray,
    E: float,
    nu: float,
    width: float,
    root_radius: float | None = None,
) -> np.ndarray:
    """Bending + shear + axial compression compliance [mm/N] of one tooth of `gear` (external
    or internal) loaded at `contact_radius`, a cantilever from `root_radius` (default: the
    gear's own root circle) sliced perpendicular to its centre line.

    A slice at centre-line distance u from the root has half thickness h(u) (the flank's
    distance from the centre line); with the contact point at u_c, lateral offset h_c and
    force angle beta, the moment is M = F (cos(beta) (u_c - u) - sin(beta) h_c), the shear
    force F cos(beta) and the compression F sin(beta); the energies M^2 / (2 E I), 1.2 V^2 /
    (2 G A), N^2 / (2 E A) with I = 2 h^3 B / 3, A = 2 h B, G = E / (2 (1 + nu)) give the
    compliance. Involute slices are parametrised by the roll angle phi (r = R_b sqrt(1 +
    phi^2)), where the centre-line coordinate X = r cos(theta) has dX/dphi = R_b phi
    cos(psi), psi the flank direction, so the integrand stays smooth at the base circle.
    An external root below the base circle (the 27-tooth sun) is continued by the usual
    radial flank theta = alpha_2 from the base circle down to the root."""
    r_c = np.atleast_1d(np.asarray(contact_radius, dtype=float))
    Rb = gear.base_radius
    root = gear.root_radius if root_radius is None else float(root_radius)
    phi_c = np.sqrt(np.maximum((r_c / Rb) ** 2 - 1.0, 0.0))
    beta = load_direction(gear, r_c)[:, None]
    theta_c = gear.tooth_half_angle(r_c)[:, None]
    x_c = r_c[:, None] * np.cos(theta_c)
    h_c = r_c[:, None] * np.sin(theta_c)
    cb, sb = np.cos(beta), np.sin(beta)

    def energy(x: np.ndarray, h: np.ndarray, dx: np.ndarray) -> np.ndarray:
        m = cb * np.abs(x_c - x) - sb * h_c  # moment per unit force
        density = 3.0 * m**2 / (2.0 * E * width * portable.cube(h)) + 1.2 * (1.0 + nu) * cb**2 / (E * width * h) + sb**2 / (2.0 * E * width * h)
        return (density * dx).sum(axis=1)

    phi_root = math.sqrt(max((root / Rb) ** 2 - 1.0, 0.0))
    if gear.internal:  # the root lies outside the contact: phi from the contact to the root
        lo, hi = phi_c, np.full_like(phi_c, phi_root)
        sign = 1.0
        base_angle = gear.internal_base_half_angle
    else:
        lo, hi = np.full_like(phi_c, phi_root), phi_c
        sign = -1.0
        base_angle = gear.base_half_angle
    phi, w = _gauss_nodes(lo, hi)
    psi = base_angle + sign * phi  # flank direction relative to the centre line
    theta = psi - sign * portable.arctan(phi)  # external: alpha_2 - inv(alpha_r); internal: beta_2 + inv(alpha_r)
    r = Rb * np.sqrt(1.0 + phi**2)
    total = energy(r * np.cos(theta), r * np.sin(theta), Rb * phi * np.abs(np.cos(psi)) * w)
    if not gear.internal and root < Rb:
        rr, wr = _gauss_nodes(np.full_like(r_c, root), np.full_like(r_c, Rb))
        a2 = gear.base_half_angle
        total = total + energy(rr * math.cos(a2), rr * math.sin(a2), math.cos(a2) * wr)
    return total


def fillet_compliance(gear: Gear, contact_radius: np.ndarray, E: float, width: float, bore_ratio: float) -> np.ndarray:
    """Sainsot et al. (2004) fillet-foundation compliance [mm/N] (Eq. 31) at the tooth's own
    root circle: theta_f the tooth's half angle there, S_f = 2 r_f theta_f, u_f the distance
    along the centre line from the root to where the line of action crosses it (at R_b /
    cos(beta) from the centre), h_f = 1 / bore_ratio (for the ring: docs/model.md)."""
    r_c = np.atleast_1d(np.asarray(contact_radius, dtype=float))
    beta = load_direction(gear, r_c)
    root = gear.root_radius
    theta_f = float(gear.tooth_half_angle(root))
    s_f = 2.0 * root * theta_f
    h_f = 1.0 / bore_ratio
    crossing = gear.base_radius / np.cos(beta)
    u_f = (root * math.cos(theta_f) - crossing) if gear.internal else (crossing - root * math.cos(theta_f))
    return _foundation(beta, u_f / s_f, h_f, theta_f, E, width)


def own_tooth_compliance(gear: Gear, contact_radius: np.ndarray, E: float, nu: float, width: float, bore_ratio: float) -> np.ndarray:
    """The "internal" tooth model: beam from the own root circle plus its fillet foundation."""
    return beam_compliance(gear, contact_radius, E, nu, width) + fillet_compliance(gear, contact_radius, E, width, bore_ratio)


def hertz_stiffness(E: float, nu: float, width: float) -> float:
    """Eq. (27): k_h = pi E B / (4 (1 - nu^2)) [N/mm]."""
    return math.pi * E * width / (4.0 * (1.0 - nu**2))


def thermal_deformation(
    gear: Gear, contact_radius: np.ndarray, gamma: float, rise_root: float, rise_tip: float, own_thickness: bool = False
) -> np.ndarray:
    """Eq. (33) as read in docs/model.md: thermal growth of the tooth along the line of
    action at the contact point [mm], for a log-radial temperature field (Eq. 36) running
    from `rise_root` at the root circle to `rise_tip` at the tip circle (inward for the ring).
    The tooth thickness S(R) is the gear's own (internal for the ring) with `own_thickness`,
    else that of the external tooth of equal tooth count (the "external-equivalent" model)."""
    r_root, r_tip = gear.root_radius, gear.tip_radius
    r = np.asarray(contact_radius, dtype=float)
    span = math.log(r_tip / r_root)

    def rise(x: np.ndarray) -> np.ndarray:
        return rise_root + (rise_tip - rise_root) * portable.log(x / r_root) / span

    # Integral of the log profile from the root circle to r, in closed form.
    integral = rise_root * (r - r_root) + (rise_tip - rise_root) / span * (
        r * portable.log(r / r_root) - (r - r_root)
    )
    alpha_r = portable.arccos(np.clip(gear.base_radius / r, -1.0, 1.0))
    if own_thickness:
        thickness = np.maximum(gear.tooth_thickness(r), 0.0)
    else:
        thickness = 2.0 * r * np.maximum(gear.half_angle_at(r), 0.0)
    return gamma * np.abs(integral) * np.sin(alpha_r) + 0.5 * thickness * gamma * rise(r) * np.cos(alpha_r)


def pair_stiffness(
    geo: TrainGeometry,
    which: str,
    xi: np.ndarray,
    *,
    E: float,
    nu: float,
    width: float,
    bore_ratio: float,
    temperature: bool,
    gamma: float,
    rise_root: float,
    rise_tip: float,
    line_load: float,
    ring_tooth: str = "internal",
) -> np.ndarray:
    """Stiffness [N/mm] of one tooth pair in contact at path positions `xi` [mm] of the
    'sun_planet' or 'planet_ring' pair (Eq. 26: springs in series), with the tooth model
    `ring_tooth` ("internal" or "external-equivalent", see the module docstring)."""
    xi = np.asarray(xi, dtype=float)
    if which == "sun_planet":
        pair, g1, g2 = geo.sun_planet, geo.sun, geo.planet
    elif which == "planet_ring":
        pair, g1, g2 = geo.planet_ring, geo.planet, geo.ring
    else:
        raise ValueError(which)
    if ring_tooth not in RING_TOOTH_MODELS:
        raise ValueError(ring_tooth)
    arm1, arm2 = pair.arms(xi)
    r1 = np.hypot(g1.base_radius, arm1)  # contact radius on member 1 (arm from its tangent point)
    r2 = np.hypot(g2.base_radius, arm2)
    compliance = 1.0 / hertz_stiffness(E, nu, width)
    if ring_tooth == "internal":
        for gear, radius in ((g1, r1), (g2, r2)):
            compliance = compliance + own_tooth_compliance(gear, radius, E, nu, width, bore_ratio)
    else:
        compliance = compliance + tooth_compliance(g1, arm1 / g1.base_radius - g1.base_half_angle, E, nu, width, bore_ratio)
        if g2.internal:
            # The ring tooth is treated as the external tooth of equal tooth count (the paper's
            # K_s = K_r choice), loaded at the mirror position about the pitch point, so that
            # contact at the ring tip loads the equivalent tooth at its tip.
            roll = math.tan(g2.pressure_angle) - (arm2 - g2.base_radius * math.tan(g2.pressure_angle)) / g2.base_radius
        else:
            roll = arm2 / g2.base_radius
        compliance = compliance + tooth_compliance(g2, roll - g2.base_half_angle, E, nu, width, bore_ratio)
    if temperature:
        own = ring_tooth == "internal"
        delta = thermal_deformation(g1, r1, gamma, rise_root, rise_tip, own) + thermal_deformation(
            g2, r2, gamma, rise_root, rise_tip, own
        )
        # Eq. (32): k_t = dF / d(delta_t). The contact temperature rise is taken to scale
        # with the load, so the increment ratio is the nominal force over its deformation.
        compliance = compliance + delta / (line_load * width)
    return 1.0 / compliance


def mesh_stiffness(pair_k: Callable[[np.ndarray], np.ndarray], pair: PairGeometry, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mesh stiffness over the mesh phase (0..1) and the load share of the pair that
    entered last (L1); single-tooth contact gives L1 = 1."""
    phase = np.asarray(phase, dtype=float)
    xi_new = phase * pair.base_pitch
    k_new = pair_k(xi_new)
    xi_old = xi_new + pair.base_pitch
    double = xi_old <= pair.path_length
    k_old = np.where(double, pair_k(np.minimum(xi_old, pair.path_length)), 0.0)
    total = k_new + k_old
    return total, k_new / total
