"""Events on a branch: the test functions' sign changes between two accepted points, located by
the corrector (a bracketing search in arclength) and typed: folds, branch points, period
doublings, Neimark-Sacker points, grazings and changes of the contact sequence."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from .corrector import _Corrector, _Point
from .results import Bifurcation
from .signatures import COMPLEX_TOL, _stability_changed, crossing

KINDS = ("fold", "branch-point", "period-doubling", "neimark-sacker", "grazing", "contact-sequence")
STABILITY_KINDS = KINDS[:4]


class _Locator(_Corrector):
    """The events between two accepted points of a branch, located by the corrector and typed."""

    def events(self, a: _Point, b: _Point, index: int) -> list[Bifurcation]:
        found: list[Bifurcation] = []
        sigma_b = float(a.tangent @ (b.u - a.u))
        if _stability_changed(a.signature, b.signature):
            found.extend(self._stability_events(a, b, index))
        elif a.tangent[-1] * b.tangent[-1] < 0:
            fold = self._locate_fold(a, b, sigma_b, index, through_one=False)
            if fold is not None:
                found.append(fold)
        if a.contacts is not None and b.contacts is not None:
            found.extend(self._contact_events(a, b, sigma_b, index))
        return found

    def _bracket(self, a: _Point, b: _Point, sigma_b: float, f: Callable[[_Point], float]
                 ) -> tuple[_Point, _Point, float, float] | None:
        """Illinois regula falsi on f along the arclength from a; (left, right, f_l, f_r) with
        the bracket in arclength below locate_tol, or None if a corrector fails."""
        lo, hi = 0.0, sigma_b
        f_lo, f_hi = f(a), f(b)
        p_lo, p_hi = a, b
        side = 0
        for _ in range(60):
            if abs(hi - lo) <= self.st.locate_tol:
                break
            s = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
            # keep the trial strictly inside, and bisect when regula falsi stalls
            margin = 0.05 * abs(hi - lo)
            if not (min(lo, hi) + margin < s < max(lo, hi) - margin):
                s = 0.5 * (lo + hi)
            w = (s - lo) / (hi - lo)
            point = self._along(a, s, (1 - w) * p_lo.u + w * p_hi.u)
            if point is None:
                return None
            fs = f(point)
            if fs == 0.0:
                return point, point, fs, fs
            if (fs > 0) == (f_lo > 0):
                lo, f_lo, p_lo = s, fs, point
                if side == -1:
                    f_hi *= 0.5
                side = -1
            else:
                hi, f_hi, p_hi = s, fs, point
                if side == 1:
                    f_lo *= 0.5
                side = 1
        return p_lo, p_hi, f_lo, f_hi

    def _stability_events(self, a: _Point, b: _Point, index: int, depth: int = 0) -> list[Bifurcation]:
        """The crossings of the unit circle between a and b, each located and typed from the
        signatures on the two sides of its bracket (so the type and the counts agree: a
        Neimark-Sacker moves 2, a fold, branch point or period doubling 1); a step holding
        more than one (at event_ds) is split at the located one and searched on both sides."""
        sa, sb = a.signature, b.signature
        if not _stability_changed(sa, sb) or depth > 8:
            return []
        what = crossing(sa, sb)
        sigma_b = float(a.tangent @ (b.u - a.u))
        k = min(sa[0], sb[0])  # by modulus, the (k+1)-th multiplier is one that crosses

        def modulus(p: _Point) -> float:
            return float(abs(p.multipliers[k]) - 1.0)

        def through(target: float, slot: int) -> Callable[[_Point], float]:
            # sign det(J - target I) times the distance of the nearest multiplier to target:
            # continuous, and linear in the crossing multiplier near the event
            return lambda p: float(p.signature[slot] * np.abs(p.multipliers - target).min())

        f = {"plus": through(1.0, 1), "minus": through(-1.0, 2)}.get(what or "", modulus)
        if not f(a) * f(b) < 0:
            f = modulus
        got = self._bracket(a, b, sigma_b, f) if f(a) * f(b) < 0 else None
        if got is None:
            # not located (a corrector failed inside the step, or no test function changes
            # sign): reported at the nearer end with the whole step as its tolerance
            return [self._typed(a, b, a, b, a if abs(f(a)) <= abs(f(b)) else b, index, abs(sigma_b), located=False)]
        left, right, _, _ = got
        at = left if abs(f(left)) <= abs(f(right)) else right
        width = float(abs(self._arc(a, right) - self._arc(a, left)))
        out = [self._typed(a, b, left, right, at, index, width, located=True)]
        if _stability_changed(left.signature, sa) and left is not a:
            out = self._stability_events(a, left, index, depth + 1) + out
        if _stability_changed(right.signature, sb) and right is not b:
            out += self._stability_events(right, b, index, depth + 1)
        return out

    def _typed(self, a: _Point, b: _Point, left: _Point, right: _Point, at: _Point, index: int, width: float,
               located: bool) -> Bifurcation:
        """The event between `left` and `right` (at `at`), typed by the change of signature
        across it and, for a double crossing, by its multiplier (a complex pair or real)."""
        sl, sr = left.signature, right.signature
        what = crossing(sl, sr)
        mult = at.multipliers
        if what == "plus":
            i = int(np.argmin(np.abs(mult - 1.0)))
        elif what == "minus":
            i = int(np.argmin(np.abs(mult + 1.0)))
        else:
            i = int(np.argmin(np.abs(np.abs(mult) - 1.0)))
        mu = complex(mult[i])
        pair = abs(mu.imag) > COMPLEX_TOL * abs(mu)
        evidence: dict[str, Any] = {"multiplier": [mu.real, mu.imag], "unstable_left": sl[0], "unstable_right": sr[0],
                                    "det_minus_left": sl[1], "det_minus_right": sr[1], "det_plus_left": sl[2],
                                    "det_plus_right": sr[2], "located": located}
        if not located:
            evidence["unstable_left"], evidence["unstable_right"] = a.signature[0], b.signature[0]
        turn = a.tangent[-1] * b.tangent[-1] < 0
        if what is None or what == "":
            # two events inside one located bracket (or none resolved): the multiplier decides,
            # the counts on both sides are reported as they are
            what = "double" if pair else ("minus" if mu.real < 0 else "plus")
            evidence["resolved"] = False
        if what == "double":
            if pair:
                kind = "neimark-sacker"
                evidence["angle"] = abs(math.atan2(mu.imag, mu.real))
            else:
                kind = "period-doubling" if mu.real < 0 else "branch-point"
                evidence["multiplicity"] = int((np.abs(mult - mu) < 1e-3).sum())
        elif what == "minus":
            kind = "period-doubling"
        elif turn:
            fold = self._locate_fold(a, b, float(a.tangent @ (b.u - a.u)), index, through_one=True) if located else None
            if fold is not None:
                fold.evidence.update({k: v for k, v in evidence.items() if k != "multiplier"})
                return fold
            kind = "fold"
        else:
            kind = "branch-point"
            evidence["multiplicity"] = int((np.abs(mult - mu) < 1e-3).sum())
        return self._bif(kind, at, width, index, evidence)

    def _locate_fold(self, a: _Point, b: _Point, sigma_b: float, index: int, through_one: bool) -> Bifurcation | None:
        def f(p: _Point) -> float:
            return float(p.tangent[-1])

        got = self._bracket(a, b, sigma_b, f)
        if got is None:
            return None
        left, right, _, _ = got
        at = left if abs(f(left)) <= abs(f(right)) else right
        width = float(abs(self._arc(a, right) - self._arc(a, left)))
        near_one = at.multipliers[np.argmin(np.abs(at.multipliers - 1.0))]
        evidence = {"multiplier": [float(near_one.real), float(near_one.imag)], "dlam_left": float(a.tangent[-1]),
                    "dlam_right": float(b.tangent[-1]), "stability_changes": through_one}
        return self._bif("fold", at, width, index, evidence)

    def _contact_events(self, a: _Point, b: _Point, sigma_b: float, index: int) -> list[Bifurcation]:
        ca, cb = a.contacts, b.contacts
        assert ca is not None and cb is not None
        if np.array_equal(ca.crossings, cb.crossings):
            if ca.word() == cb.word():
                return []
            kind = "contact-sequence"

            def same(p: _Point) -> float:
                return -1.0 if p.contacts is not None and p.contacts.word() == ca.word() else 1.0
        else:
            kind = "grazing"

            def same(p: _Point) -> float:
                return -1.0 if p.contacts is not None and np.array_equal(p.contacts.crossings, ca.crossings) else 1.0
        lo, hi = 0.0, sigma_b
        p_lo, p_hi = a, b
        while abs(hi - lo) > self.st.locate_tol:
            s = 0.5 * (lo + hi)
            point = self._along(a, s, 0.5 * (p_lo.u + p_hi.u))
            if point is None:
                return []
            if same(point) < 0:
                lo, p_lo = s, point
            else:
                hi, p_hi = s, point
        width = abs(hi - lo)
        evidence: dict[str, Any] = {}
        assert p_lo.contacts is not None and p_hi.contacts is not None
        if kind == "grazing":
            changed = np.argwhere(p_lo.contacts.crossings != p_hi.contacts.crossings)
            m, j = (int(changed[0, 0]), int(changed[0, 1])) if len(changed) else (0, 0)
            # the extremum that touches the level, on the side where it does not cross yet
            near = p_lo if p_lo.contacts.crossings[m, j] < p_hi.contacts.crossings[m, j] else p_hi
            assert near.contacts is not None
            evidence = {"mesh": m, "level": 1 if j == 0 else -1,
                        "crossings_left": int(p_lo.contacts.crossings[m, j]),
                        "crossings_right": int(p_hi.contacts.crossings[m, j]),
                        "extremum_distance": float(near.contacts.graze[m, j])}
            at = near
        else:
            at = p_hi
            evidence = {"sequence_left": [list(e) for e in p_lo.contacts.word()],
                        "sequence_right": [list(e) for e in p_hi.contacts.word()],
                        "mesh": next((m for m, (u, v) in enumerate(zip(p_lo.contacts.word(), p_hi.contacts.word()))
                                      if u != v), -1)}
        return [self._bif(kind, at, width, index, evidence)]

    def _arc(self, a: _Point, p: _Point) -> float:
        return float(a.tangent @ (p.u - a.u))

    def _bif(self, kind: str, at: _Point, width: float, index: int, evidence: dict[str, Any]) -> Bifurcation:
        evidence = dict(evidence, residual=at.residual)
        return Bifurcation(kind, at.lam, at.x.copy(), self.pmap.period, at.multipliers.copy(), width,
                           (index, index + 1), evidence, at.cycle.copy())
