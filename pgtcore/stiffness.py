"""Tooth-pair stiffness by the potential energy method, with temperature stiffness.

Single tooth (Tian/Yang-Lin, Eqs. 27-30 for a tooth rooted at the base circle), fillet
foundation by Sainsot et al. (2004, Eq. 31) and the temperature stiffness of Eqs. (32)-(36)
as documented in docs/model.md. Units: N, mm; stiffness in N/mm.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .geometry import Gear, PairGeometry, TrainGeometry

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


def tooth_compliance(gear: Gear, alpha1: np.ndarray, E: float, nu: float, width: float, bore_ratio: float) -> np.ndarray:
    """Bending + shear + axial compression + fillet foundation compliance [mm/N] of one
    external tooth loaded at `alpha1` (angle between the force and the normal to the tooth
    centre line, Tian's alpha_1 = roll angle - alpha_2)."""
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
    bending = 3.0 * (1.0 + c1 * (arm * np.sin(a) - np.cos(a))) ** 2 * arm * np.cos(a) / (2.0 * E * width * den**3)
    shear = 1.2 * (1.0 + nu) * arm * np.cos(a) * c1**2 / (E * width * den)
    axial = arm * np.cos(a) * s1**2 / (2.0 * E * width * den)
    body = ((bending + shear + axial) * w).sum(axis=1)

    root = gear.pitch_radius - gear.dedendum_coef * gear.module  # the external-equivalent tooth
    theta_f = float(gear.half_angle_at(root))
    s_f = 2.0 * root * theta_f
    h_f = 1.0 / bore_ratio  # r_f / r_int
    u_f = gear.base_radius / np.cos(alpha1) - root * math.cos(theta_f)
    ratio = u_f / s_f
    fillet = np.cos(alpha1) ** 2 / (E * width) * (
        _sainsot("L", h_f, theta_f) * ratio**2
        + _sainsot("M", h_f, theta_f) * ratio
        + _sainsot("P", h_f, theta_f) * (1.0 + _sainsot("Q", h_f, theta_f) * np.tan(alpha1) ** 2)
    )
    return body + fillet


def hertz_stiffness(E: float, nu: float, width: float) -> float:
    """Eq. (27): k_h = pi E B / (4 (1 - nu^2)) [N/mm]."""
    return math.pi * E * width / (4.0 * (1.0 - nu**2))


def thermal_deformation(gear: Gear, contact_radius: np.ndarray, gamma: float, rise_root: float, rise_tip: float) -> np.ndarray:
    """Eq. (33) as read in docs/model.md: thermal growth of the tooth along the line of
    action at the contact point [mm], for a log-radial temperature field (Eq. 36) running
    from `rise_root` at the root circle to `rise_tip` at the tip circle (inward for the ring)."""
    r_root, r_tip = gear.root_radius, gear.tip_radius
    r = np.asarray(contact_radius, dtype=float)
    span = math.log(r_tip / r_root)

    def rise(x: np.ndarray) -> np.ndarray:
        return rise_root + (rise_tip - rise_root) * np.log(x / r_root) / span

    # Integral of the log profile from the root circle to r, in closed form.
    integral = rise_root * (r - r_root) + (rise_tip - rise_root) / span * (
        r * np.log(r / r_root) - (r - r_root)
    )
    alpha_r = np.arccos(np.clip(gear.base_radius / r, -1.0, 1.0))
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
) -> np.ndarray:
    """Stiffness [N/mm] of one tooth pair in contact at path positions `xi` [mm] of the
    'sun_planet' or 'planet_ring' pair (Eq. 26: springs in series)."""
    xi = np.asarray(xi, dtype=float)
    if which == "sun_planet":
        pair, g1, g2 = geo.sun_planet, geo.sun, geo.planet
    elif which == "planet_ring":
        pair, g1, g2 = geo.planet_ring, geo.planet, geo.ring
    else:
        raise ValueError(which)
    arm1, arm2 = pair.arms(xi)
    compliance = 1.0 / hertz_stiffness(E, nu, width)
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
        r1 = np.hypot(g1.base_radius, arm1)
        r2 = np.hypot(g2.base_radius, arm2)
        delta = thermal_deformation(g1, r1, gamma, rise_root, rise_tip) + thermal_deformation(
            g2, r2, gamma, rise_root, rise_tip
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
