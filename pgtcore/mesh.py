"""Mesh functions over one mesh cycle as piecewise Chebyshev series, and the per-period
step grid aligned to every known switching time.

Each mesh type (sun-planet, planet-ring) has breakpoints in the mesh phase (0..1) where
its stiffness, load sharing or friction sign jump: the start of the cycle (a pair enters),
the end of double-tooth contact (contact_ratio - 1) and the pitch-point passages. On each
piece every function is smooth and stored as a Chebyshev series, so an RK4 step that stays
inside one piece keeps its fourth order.

With `ring_mesh_stiffness="sun"` the ring table's stiffness is the sun table's, shifted
into the ring table's phase frame (planet 1); its breakpoints then also contain the sun
breakpoints shifted the same way, so every step still stays inside one smooth piece.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev as cheb

from .geometry import PairGeometry, TrainGeometry, planet_mesh_phases, train_geometry
from .params import Params
from .stiffness import mesh_stiffness, pair_stiffness

CHEB_DEGREE = 16
SUN_FUNCS = ("k", "q_s", "q_ps", "q_2s")  # h_X = 1 + mu_s q_X (Eqs. 19, 21, 23)
RING_FUNCS = ("k", "q_r", "q_pr")  # h_X = 1 + mu_r q_X (Eqs. 20, 22)


@dataclass(frozen=True)
class MeshTables:
    """Piecewise Chebyshev representation of both mesh types, dimensionless."""

    breaks: np.ndarray  # (2, max_pieces + 1), padded with 1.0
    n_pieces: np.ndarray  # (2,)
    coeffs: np.ndarray  # (2, max_pieces, 4, CHEB_DEGREE + 1); ring uses rows 0..2
    sun_phases: np.ndarray  # (N,) mesh-phase offsets of the sun meshes
    ring_phases: np.ndarray  # (N,)
    contact_ratio_sun: float
    contact_ratio_ring: float
    mean_sun_stiffness: float  # k_sp [N/mm], the normalising stiffness
    mean_ring_stiffness: float  # mean planet-ring stiffness [N/mm] (dimensional)

    def evaluate(self, mesh_type: int, func: int, phase: np.ndarray) -> np.ndarray:
        """Evaluate one tabulated function at mesh phases in [0, 1) (for tests and plots)."""
        phase = np.mod(np.asarray(phase, dtype=float), 1.0)
        n = self.n_pieces[mesh_type]
        b = self.breaks[mesh_type, : n + 1]
        piece = np.clip(np.searchsorted(b, phase, side="right") - 1, 0, n - 1)
        out = np.empty_like(phase)
        for j in range(n):
            sel = piece == j
            u = 2.0 * (phase[sel] - b[j]) / (b[j + 1] - b[j]) - 1.0
            out[sel] = cheb.chebval(u, self.coeffs[mesh_type, j, func])
        return out


def geometry_of(p: Params) -> TrainGeometry:
    return train_geometry(p.z_sun, p.z_planet, p.z_ring, p.module, p.pressure_angle_deg, p.addendum_coef, p.dedendum_coef)


def mesh_tables(p: Params) -> MeshTables:
    """Tables for `p`; cached on the fields they depend on, so a scan over omega, eps, F,
    damping, backlash or friction builds them once."""
    return _mesh_tables_cached(p.stiffness_key(), p.replace(omega=2.7, eps1=0, eps2=0, F1=0, F2=0, mu_s=0, mu_r=0))


@functools.lru_cache(maxsize=64)
def _mesh_tables_cached(key: tuple, p: Params) -> MeshTables:
    geo = geometry_of(p)
    kw = dict(
        E=p.youngs_modulus_gpa * 1e3,
        nu=p.poisson,
        width=p.face_width,
        bore_ratio=p.bore_ratio,
        temperature=p.temperature_effect,
        gamma=p.thermal_expansion,
        rise_root=p.body_temperature_rise,
        rise_tip=p.tip_temperature_rise,
        line_load=p.reference_line_load,
        ring_tooth=p.ring_tooth,
    )
    pair_k = {
        "sun_planet": lambda xi: pair_stiffness(geo, "sun_planet", xi, **kw),
        "planet_ring": lambda xi: pair_stiffness(geo, "planet_ring", xi, **kw),
    }
    pairs = {"sun_planet": geo.sun_planet, "planet_ring": geo.planet_ring}
    breaks = {name: _breakpoints(pair) for name, pair in pairs.items()}

    n = p.n_planets
    sun_default, ring_default = planet_mesh_phases(p.z_sun, p.z_ring, n)
    sun_phases = np.mod(np.asarray(p.sun_mesh_phases if p.sun_mesh_phases is not None else sun_default, dtype=float), 1.0)
    ring_rel = np.asarray(p.ring_mesh_phases if p.ring_mesh_phases is not None else ring_default, dtype=float)
    gamma_rs = geo.ring_sun_phase if p.ring_mesh_phase is None else p.ring_mesh_phase
    ring_phases = np.mod(gamma_rs + ring_rel, 1.0)
    # Ring phase phi_r = t/T + ring_phases[0] meets sun phase phi_s = phi_r - sun_lag (planet 1).
    sun_lag = float(ring_phases[0] - sun_phases[0])
    ring_is_sun = p.ring_mesh_stiffness == "sun"
    if ring_is_sun:
        breaks["planet_ring"] = _merged_breaks(breaks["planet_ring"], np.mod(breaks["sun_planet"] + sun_lag, 1.0))

    def dimensional_k(name: str, phase: np.ndarray) -> np.ndarray:
        return mesh_stiffness(pair_k[name], pairs[name], phase)[0]

    mean_k = {name: _piecewise_mean(lambda ph, n=name: dimensional_k(n, ph), breaks[name]) for name in pairs}
    k_sp = mean_k["sun_planet"]

    def stiffness(name: str, phase: np.ndarray) -> np.ndarray:
        eps = pairs[name].contact_ratio
        scale = 1.0 if name == "sun_planet" else p.ring_stiffness_ratio
        if p.stiffness == "analytic":
            return dimensional_k(name, phase) / k_sp
        if p.stiffness == "rectangular":
            rho = p.stiffness_ratio
            single = 1.0 / ((eps - 1.0) * rho + (2.0 - eps))
            return scale * single * np.where(phase < eps - 1.0, rho, 1.0)
        return scale * (1.0 + p.harmonic_amplitude * np.cos(2 * np.pi * phase))

    R_sb, R_pb, R_cb = geo.sun.base_radius, geo.planet.base_radius, geo.carrier_base_radius
    kappa = p.sun_carrier_inertia_ratio
    sun_weight = (R_sb + kappa * R_cb) / (R_sb**2 + kappa * R_cb**2)  # g_s = weight * S_s (Eq. 17)

    def friction_terms(name: str, phase: np.ndarray) -> list[np.ndarray]:
        pair = pairs[name]
        _, share_new = mesh_stiffness(pair_k[name], pair, phase)
        terms = None
        for xi, share in ((phase * pair.base_pitch, share_new), ((phase + 1.0) * pair.base_pitch, 1.0 - share_new)):
            in_contact = xi <= pair.path_length
            lam = np.where(xi < pair.pitch_xi, -1.0, 1.0)  # approach: -1, recess: +1
            weight = np.where(in_contact, lam * share, 0.0)
            arm1, arm2 = pair.arms(np.minimum(xi, pair.path_length))
            if name == "sun_planet":  # arm1: sun S_s, arm2: planet S_ps
                g = [sun_weight * arm1, arm2 / R_pb, arm1 / R_cb]
            else:  # arm1: planet S_pr, arm2: ring S_r
                g = [arm2 / R_cb, arm1 / R_pb]
            contrib = [weight * gi for gi in g]
            terms = contrib if terms is None else [a + b for a, b in zip(terms, contrib)]
        return terms

    max_pieces = max(len(b) - 1 for b in breaks.values())
    coeffs = np.zeros((2, max_pieces, 4, CHEB_DEGREE + 1))
    padded = np.ones((2, max_pieces + 1))
    n_pieces = np.zeros(2, dtype=np.int64)
    nodes = np.cos(np.pi * (np.arange(CHEB_DEGREE + 1) + 0.5) / (CHEB_DEGREE + 1))  # first kind, in (-1, 1)
    for t, name in enumerate(("sun_planet", "planet_ring")):  # the sun first: "sun" reads it
        b = breaks[name]
        n_pieces[t] = len(b) - 1
        padded[t, : len(b)] = b
        for j in range(len(b) - 1):
            phase = b[j] + 0.5 * (nodes + 1.0) * (b[j + 1] - b[j])
            if name == "planet_ring" and ring_is_sun:
                # The sun table's own polynomial, re-expanded on this sub-piece of one of its
                # pieces: exact up to rounding, so k_r(t) == k_s(t) to ~1e-15, not merely to
                # the fit error of a second fit of the analytic stiffness.
                sun_b = padded[0, : n_pieces[0] + 1]
                k = _evaluate_pieces(sun_b, coeffs[0, : n_pieces[0], 0], np.mod(phase - sun_lag, 1.0))
            else:
                k = stiffness(name, phase)
            funcs = [k] + friction_terms(name, phase)
            for f, values in enumerate(funcs):
                coeffs[t, j, f] = cheb.chebfit(nodes, values, CHEB_DEGREE)

    return MeshTables(
        breaks=padded,
        n_pieces=n_pieces,
        coeffs=coeffs,
        sun_phases=sun_phases,
        ring_phases=ring_phases,
        contact_ratio_sun=geo.sun_planet.contact_ratio,
        contact_ratio_ring=geo.planet_ring.contact_ratio,
        mean_sun_stiffness=k_sp,
        mean_ring_stiffness=k_sp if ring_is_sun else mean_k["planet_ring"],
    )


def _merged_breaks(own: np.ndarray, extra: np.ndarray, gap: float = 1e-9) -> np.ndarray:
    """Union of two breakpoint sets in [0, 1]; points closer than `gap` are one (a sliver
    piece would only hold rounding)."""
    points = np.unique(np.concatenate([own, extra, [0.0, 1.0]]))
    keep = [points[0]]
    for x in points[1:]:
        if x - keep[-1] > gap:
            keep.append(x)
    keep[-1] = 1.0
    return np.array(keep)


def _evaluate_pieces(b: np.ndarray, coeffs: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Evaluate one piecewise Chebyshev function (breaks `b`, coefficients per piece)."""
    piece = np.clip(np.searchsorted(b, phase, side="right") - 1, 0, len(b) - 2)
    out = np.empty_like(phase)
    for j in np.unique(piece):
        sel = piece == j
        u = 2.0 * (phase[sel] - b[j]) / (b[j + 1] - b[j]) - 1.0
        out[sel] = cheb.chebval(u, coeffs[j])
    return out


def _breakpoints(pair: PairGeometry) -> np.ndarray:
    points = [0.0, 1.0, pair.contact_ratio - 1.0]
    pitch = pair.pitch_xi / pair.base_pitch  # the entering pair reaches the pitch point
    for crossing in (pitch, pitch - 1.0):  # ... or the leaving pair does
        if 0.0 < crossing < 1.0:
            points.append(crossing)
    return np.unique(np.array(points))


def _piecewise_mean(f, b: np.ndarray, order: int = 32) -> float:
    x, w = np.polynomial.legendre.leggauss(order)
    total = 0.0
    for lo, hi in zip(b[:-1], b[1:]):
        total += 0.5 * (hi - lo) * np.dot(w, f(lo + 0.5 * (x + 1.0) * (hi - lo)))
    return float(total)


@dataclass(frozen=True)
class StepGrid:
    """RK4 steps of one excitation period T, in units of T, split at every breakpoint of
    every mesh so that no step straddles a discontinuity."""

    tau0: np.ndarray  # (n_steps,) start of each step
    dtau: np.ndarray  # (n_steps,)
    piece: np.ndarray  # (n_steps, 2N) piece index of each mesh during the step
    wrap: np.ndarray  # (n_steps, 2N) integer to subtract from tau + phase offset


def step_grid(tables: MeshTables, steps_per_period: int) -> StepGrid:
    offsets = np.concatenate([tables.sun_phases, tables.ring_phases])
    types = np.array([0] * len(tables.sun_phases) + [1] * len(tables.ring_phases))
    cuts = [0.0, 1.0]
    for off, t in zip(offsets, types):
        b = tables.breaks[t, : tables.n_pieces[t] + 1]
        cuts.extend(np.mod(b - off, 1.0))
    cuts = np.unique(np.round(np.array(cuts), 14))
    cuts = cuts[(cuts >= 0.0) & (cuts <= 1.0)]
    cuts = np.unique(np.concatenate([[0.0], cuts, [1.0]]))
    cuts = cuts[np.concatenate([[True], np.diff(cuts) > 1e-12])]
    cuts[-1] = 1.0
    tau0, dtau = [], []
    h = 1.0 / steps_per_period
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        n = max(1, int(np.ceil((hi - lo) / h - 1e-9)))
        edges = lo + (hi - lo) * np.arange(n + 1) / n
        edges[-1] = hi
        tau0.extend(edges[:-1])
        dtau.extend(np.diff(edges))
    tau0, dtau = np.array(tau0), np.array(dtau)
    mid = tau0 + 0.5 * dtau
    shifted = mid[:, None] + offsets[None, :]
    wrap = np.floor(shifted)
    phase = shifted - wrap
    piece = np.empty(shifted.shape, dtype=np.int64)
    for m, t in enumerate(types):
        b = tables.breaks[t, : tables.n_pieces[t] + 1]
        piece[:, m] = np.clip(np.searchsorted(b, phase[:, m], side="right") - 1, 0, tables.n_pieces[t] - 1)
    return StepGrid(tau0=tau0, dtau=dtau, piece=piece, wrap=wrap)


def stiffness_summary(p: Params) -> dict[str, float]:
    """Mean mesh stiffnesses and double/single-tooth ratios of the tables for `p`:
    `k_sp`, `k_rp` [N/mm] (means over a mesh cycle, k_rp as tabulated, i.e. k_sp x mean
    k_r), `k_r_mean` (dimensionless mean of k_r; the mean of k_s is 1 by construction), and
    `double_single_sun` / `double_single_ring` (mean stiffness in double-tooth contact over
    the mean in single-tooth contact, from each mesh's own contact ratio)."""
    tables = mesh_tables(p)
    out = {"k_sp": tables.mean_sun_stiffness}
    for t, name, cr in ((0, "sun", tables.contact_ratio_sun), (1, "ring", tables.contact_ratio_ring)):
        b = tables.breaks[t, : tables.n_pieces[t] + 1]
        k = lambda ph, t=t: tables.evaluate(t, 0, ph)  # noqa: E731
        switch = cr - 1.0  # a breakpoint of both tables: the double part is [0, cr - 1)
        double = _piecewise_mean(k, b[b <= switch]) / switch
        single = _piecewise_mean(k, b[b >= switch]) / (1.0 - switch)
        out[f"double_single_{name}"] = double / single
        if t == 1:
            out["k_r_mean"] = _piecewise_mean(k, b)
    out["k_rp"] = out["k_r_mean"] * tables.mean_sun_stiffness
    return out


def reference_load_effect(p: Params, loads: tuple[float, ...] = (100.0, 300.0, 1000.0)) -> list[dict[str, float | None]]:
    """How the temperature stiffness's reference load F_ref (`reference_line_load`, N/mm)
    moves the stiffness: one row per load (temperature effect on) and a last row with the
    temperature effect off (`reference_line_load` None), each with stiffness_summary's
    values. For the generated report; nothing here is typed by hand."""
    rows: list[dict[str, float | None]] = []
    for load in loads:
        rows.append({"reference_line_load": float(load), **stiffness_summary(p.replace(temperature_effect=True, reference_line_load=float(load)))})
    rows.append({"reference_line_load": None, **stiffness_summary(p.replace(temperature_effect=False))})
    return rows
