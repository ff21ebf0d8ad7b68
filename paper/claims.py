"""Every checkable statement of the paper's Sect. 4, each with a check computed from the
reproduction's stores. A check sees one study (one model variant) and returns a verdict
with the evidence; nothing here is a typed-in result."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .evidence import Attractor, StudyView

REPRODUCED, PARTLY, NOT, NA = "reproduced", "partly", "not reproduced", "not checkable"


@dataclass(frozen=True)
class Verdict:
    verdict: str
    evidence: str


class Context:
    """One variant's studies and the computations on them (portraits are cached)."""

    def __init__(self, views: dict[str, StudyView], portrait: Callable[[StudyView, float, Attractor], dict],
                 linear: Callable[[StudyView, float], object]) -> None:
        self.views = views
        self._portrait, self._linear = portrait, linear
        self._cache: dict = {}

    def view(self, experiment: str) -> StudyView:
        return self.views[experiment]

    def amplitude(self, view: StudyView, value: float, a: Attractor) -> float:
        key = (view.path, value, a.label)
        if key not in self._cache:
            self._cache[key] = self._portrait(view, value, a)["amplitude"]
        return self._cache[key]

    def linear(self, view: StudyView, value: float):
        key = ("linear", view.path, value)
        if key not in self._cache:
            self._cache[key] = self._linear(view, value)
        return self._cache[key]


@dataclass(frozen=True)
class Claim:
    id: str
    where: str  # section / figure of the paper
    statement: str  # what the paper says
    experiment: str
    check: Callable[[Context], Verdict]
    # the stable periodic orbits the statement names: (scan value, period, how many distinct)
    orbits: tuple[tuple[float, int, int], ...] = ()


# -- single-initial-value statements (Sect. 4.1): the class of the response at a value --------
def _response(experiment: str, value: float, name: str | tuple[str, ...],
              extra: Callable[[Attractor], bool] | None = None, extra_text: str = "") -> Callable[[Context], Verdict]:
    names = (name,) if isinstance(name, str) else name

    def check(ctx: Context) -> Verdict:
        view = ctx.view(experiment)
        found = view.main(value)
        evidence = f"{view.scan_name} = {value:g}: {view.describe(value)}"
        if not found:
            return Verdict(NOT, evidence)
        right = [a for a in found if a.name in names]
        full = [a for a in right if extra is None or extra(a)]
        if len(full) == len(found):
            return Verdict(REPRODUCED, evidence)
        if right:
            why = f" ({extra_text} fails)" if extra is not None and len(full) < len(right) else ""
            return Verdict(PARTLY, evidence + why)
        return Verdict(NOT, evidence)

    return check


def _no_separation(a: Attractor) -> bool:
    return a.dsr >= 1.0 - 1e-9


def _separation(a: Attractor) -> bool:
    return a.dir > 0


def _backside(a: Attractor) -> bool:
    return a.bdir > 0


# -- Fig. 10: the points A..D along eps -------------------------------------------------------
def onsets(view: StudyView) -> dict[str, float | None]:
    """A: first eps with gear separation; B: first period doubling of the period-1 response
    (a P2 after P1); C: grazing after B (a flagged grazing orbit, else the DSR maximum between
    B and D); D: first chaos. None where not found."""
    eps = view.values
    order = np.argsort(eps)
    sep = [bool(view.cells["separation"][k].any()) for k in order]
    names = [view.names[k] for k in order]
    first = lambda flags: next((float(eps[order[i]]) for i, f in enumerate(flags) if f), None)  # noqa: E731
    a = first(sep)
    b = next((float(eps[order[i]]) for i in range(1, len(order)) if "P2" in names[i] and "P1" in names[i - 1]), None)
    d = first(["chaotic" in n for n in names])
    c = None
    if b is not None:
        graze = [k for k in order if eps[k] > b and (d is None or eps[k] < d)
                 and any(x.grazing for x in view.main(float(eps[k])))]
        if graze:
            c = float(eps[graze[0]])
        else:
            window = [k for k in order if eps[k] > b and (d is None or eps[k] < d)]
            if len(window) >= 3:
                dsr = view.mean("dsr")[window]
                i = int(np.nanargmax(dsr))
                if 0 < i < len(window) - 1:
                    c = float(eps[window[i]])
    return {"A": a, "B": b, "C": c, "D": d}


def _mean(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    return float(a[np.isfinite(a)].mean()) if np.isfinite(a).any() else float("nan")


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:g}"


def _order(ctx: Context) -> Verdict:
    p = onsets(ctx.view("fig10_eps"))
    evidence = ", ".join(f"{k} = {_fmt(v)}" for k, v in p.items())
    found = [v for v in p.values() if v is not None]
    if len(found) < 4:
        return Verdict(PARTLY if found else NOT, evidence + " (not all four found)")
    ordered = p["A"] < p["B"] < p["C"] < p["D"]
    bounds = 0.005 < p["A"] <= 0.02 and p["C"] <= 0.035 and p["D"] <= 0.06
    return Verdict(REPRODUCED if ordered and bounds else PARTLY if ordered else NOT,
                   evidence + ("" if bounds else " (outside the Fig. 11 panel bounds)"))


def _dsr_extremum(point: str, kind: str) -> Callable[[Context], Verdict]:
    def check(ctx: Context) -> Verdict:
        view = ctx.view("fig10_eps")
        p = onsets(view)
        if p[point] is None or p["A"] is None:
            return Verdict(NOT, f"no point {point} (" + ", ".join(f"{k} = {_fmt(v)}" for k, v in p.items()) + ")")
        eps = view.values
        order = np.argsort(eps)
        dsr = view.mean("dsr")[order]
        e = eps[order]
        k = int(np.abs(e - p[point]).argmin())
        near = slice(max(k - 2, 0), min(k + 3, len(e)))
        local = dsr[near]
        hit = (np.nanargmin(local) if kind == "min" else np.nanargmax(local)) + near.start
        lo, hi = min(hit - 1, len(e) - 1), min(hit + 1, len(e) - 1)
        is_extremum = 0 < hit < len(e) - 1 and ((dsr[hit] <= min(dsr[lo], dsr[hi])) if kind == "min"
                                                else (dsr[hit] >= max(dsr[lo], dsr[hi])))
        evidence = (f"{point} = {p[point]:g}; mean DSR around it: "
                    + ", ".join(f"{e[i]:g}: {dsr[i]:.3f}" for i in range(near.start, near.stop)))
        return Verdict(REPRODUCED if is_extremum else NOT, evidence)

    return check


def _drop_at_d(ctx: Context) -> Verdict:
    view = ctx.view("fig10_eps")
    p = onsets(view)
    if p["D"] is None:
        return Verdict(NOT, "no chaos found along the scan")
    eps = np.sort(view.values)
    k = int(np.searchsorted(eps, p["D"]))
    before, after = view.index(float(eps[max(k - 1, 0)])), view.index(float(eps[k]))
    dsr, dir_, bdir = (view.mean(n) for n in ("dsr", "dir", "bdir"))
    evidence = (f"D = {p['D']:g}: DSR {dsr[before]:.3f} -> {dsr[after]:.3f}, DIR {dir_[after]:.3f}, "
                f"BDIR {bdir[after]:.3f}")
    drop = dsr[after] < dsr[before] - 0.05
    dominated = dir_[after] > dsr[after] and bdir[after] < dir_[after]
    return Verdict(REPRODUCED if drop and dominated else PARTLY if drop or dominated else NOT, evidence)


def _backside_later(ctx: Context) -> Verdict:
    view = ctx.view("fig10_eps")
    eps = view.values
    order = np.argsort(eps)
    first = lambda flag: next((float(eps[k]) for k in order if view.cells[flag][k].any()), None)  # noqa: E731
    sep, back = first("separation"), first("backside")
    low = view.mean("dsr")[eps <= 0.02]
    high = view.mean("dsr")[eps >= 0.2]
    evidence = (f"first separation at eps = {_fmt(sep)}, first back-side contact at {_fmt(back)}; mean DSR "
                f"{_mean(low):.3f} for eps <= 0.02, {_mean(high):.3f} for eps >= 0.2")
    ok = sep is not None and back is not None and sep < back and _mean(high) < _mean(low)
    return Verdict(REPRODUCED if ok else PARTLY if sep is not None else NOT, evidence)


def _p4_flat(ctx: Context) -> Verdict:
    view = ctx.view("fig10_eps")
    eps = np.sort(view.values)
    if "P4" not in view.names[view.index(0.16)]:
        return Verdict(NOT, f"eps = 0.16: {view.describe(0.16)}")
    k = int(np.searchsorted(eps, 0.16))
    lo = hi = k
    while lo > 0 and "P4" in view.names[view.index(float(eps[lo - 1]))]:
        lo -= 1
    while hi < len(eps) - 1 and "P4" in view.names[view.index(float(eps[hi + 1]))]:
        hi += 1
    dsr = np.array([view.mean("dsr")[view.index(float(e))] for e in eps[lo:hi + 1]])
    spread = float(np.nanmax(dsr) - np.nanmin(dsr))
    return Verdict(REPRODUCED if spread < 0.05 else PARTLY,
                   f"P4 window eps {eps[lo]:g}..{eps[hi]:g}: DSR {np.nanmin(dsr):.3f}..{np.nanmax(dsr):.3f}")


# -- Fig. 12: the F scan --------------------------------------------------------------------
def _chaos_with_backside(ctx: Context) -> Verdict:
    view = ctx.view("fig12_F")
    order = np.argsort(-view.values)  # F decreasing, as the paper scans
    F = view.values
    chaos = next((float(F[k]) for k in order if "chaotic" in view.names[k]), None)
    back = next((float(F[k]) for k in order if view.cells["backside"][k].any()), None)
    evidence = f"F decreasing: first chaos at F = {_fmt(chaos)}, first back-side contact at F = {_fmt(back)}"
    if chaos is None or back is None:
        return Verdict(NOT, evidence)
    step = float(np.median(np.abs(np.diff(np.sort(F)))))
    return Verdict(REPRODUCED if abs(chaos - back) <= 2.5 * step else PARTLY, evidence)


def _f_trend(ctx: Context) -> Verdict:
    view = ctx.view("fig12_F")
    F = view.values
    dsr, bdir = view.mean("dsr"), view.mean("bdir")
    hi, lo = F >= 0.25, F <= 0.1
    evidence = (f"mean DSR {_mean(dsr[hi]):.3f} (F >= 0.25) vs {_mean(dsr[lo]):.3f} (F <= 0.1); "
                f"BDIR {_mean(bdir[hi]):.3f} vs {_mean(bdir[lo]):.3f}")
    ok_dsr = _mean(dsr[hi]) > _mean(dsr[lo])
    ok_bdir = _mean(bdir[lo]) > _mean(bdir[hi])
    return Verdict(REPRODUCED if ok_dsr and ok_bdir else PARTLY if ok_dsr or ok_bdir else NOT, evidence)


def _drive_side_only(ctx: Context) -> Verdict:
    """Fig. 12/13a: period-1, drive side only, DSR = 1 at F = 0.28; with the linear argument."""
    view = ctx.view("fig12_F")
    simulated = _response("fig12_F", 0.28, "P1", _no_separation, "DSR = 1")(ctx)
    lin = ctx.linear(view, 0.28)
    argument = (f"; the always-in-contact (D = 0, linear) response has x_s1 in [{lin.minimum:.3f}, "
                f"{lin.minimum + 2 * lin.amplitude:.3f}], mean {lin.static:.3f}, amplitude {lin.amplitude:.3f} = "
                f"{lin.ratio:.2f} x the mean deflection: "
                + ("it dips below 0, so drive-side-only contact is impossible under Eq. (18)" if lin.minimum < 0
                   else "it stays above 0, so drive-side-only contact is consistent"))
    return Verdict(simulated.verdict, simulated.evidence + argument)


# -- Sect. 4.2: coexisting responses at the panel omegas --------------------------------------
# The paper's names p_n, q_n, r_n are distinct orbits of period n; here only the period (or
# chaos) is compared: two orbits of one period are two entries.
PANELS = (
    (4.4, "16a", ("P1", "P5"), "p1 and p5"),
    (4.14, "16b", ("P1", "P3", "P5"), "p1, p3 and p5"),
    (4.08, "16c", ("P1", "P3", "P5"), "p1, p3 and q5"),
    (4.02, "16d", ("P1", "P3", "chaotic"), "p1, p3 and chaos"),
    (3.65, "16e", ("P2", "P3"), "p2 and p3"),
    (3.5, "16f", ("P3", "chaotic"), "p3 and chaos"),
    (3.2, "16g", ("P3", "P6"), "p3 and p6"),
    (2.9, "16h", ("P3", "chaotic"), "p3 and chaos"),
    (2.74, "16i", ("P3", "P4", "chaotic"), "p3, p4 and chaos"),
    (2.64, "16j", ("P3", "P4", "P4"), "p3, p4 and q4"),
    (2.4, "16k", ("P4", "P3"), "p4 and q3"),
    (2.25, "16l", ("P4", "P6"), "p4 and q6"),
    (2.05, "16m", ("P4", "chaotic"), "p4 and chaos"),
    (1.4, "16n", ("P2", "chaotic"), "q2 and chaos"),
    (0.82, "16o", ("P1", "P2"), "q1 and r2"),
)


def _coexisting(experiment: str, value: float, expected: tuple[str, ...]) -> Callable[[Context], Verdict]:
    def check(ctx: Context) -> Verdict:
        view = ctx.view(experiment)
        found = Counter(a.name for a in view.main(value))
        want = Counter(expected)
        evidence = f"omega = {value:g}: {view.describe(value)}"
        if found == want:
            return Verdict(REPRODUCED, evidence)
        common = sum((found & want).values())
        missing = ", ".join(sorted((want - found).elements()))
        extra = ", ".join(sorted((found - want).elements()))
        evidence += (f" (missing: {missing})" if missing else "") + (f" (not in the paper: {extra})" if extra else "")
        return Verdict(PARTLY if common else NOT, evidence)

    return check


def _named(view: StudyView, value: float, name: str) -> Attractor | None:
    return next((a for a in view.main(value) if a.name == name), None)


def _compare(value: float, first: str, second: str, what: str, larger: bool) -> Callable[[Context], Verdict]:
    """`first` has a larger (or smaller) amplitude or DSR than `second` at omega = value."""

    def check(ctx: Context) -> Verdict:
        view = ctx.view("fig17_basins")
        a, b = _named(view, value, first), _named(view, value, second)
        if a is None or b is None:
            return Verdict(NOT, f"omega = {value:g}: {view.describe(value)} (no {first if a is None else second})")
        if what == "amplitude":
            va, vb = ctx.amplitude(view, value, a), ctx.amplitude(view, value, b)
        else:
            va, vb = a.dsr, b.dsr
        ok = va > vb if larger else va < vb
        return Verdict(REPRODUCED if ok else NOT,
                       f"omega = {value:g}: {what} of {first} {va:.3f}, of {second} {vb:.3f}")

    return check


def _basin_shape(value: float, name: str, shape: str) -> Callable[[Context], Verdict]:
    """sieve: most cells of the basin border another basin; continuous: one connected piece
    holds >= 90 % of the basin (4-neighbour connectivity on the grid)."""

    def check(ctx: Context) -> Verdict:
        from scipy import ndimage

        view = ctx.view("fig17_basins")
        a = _named(view, value, name)
        if a is None:
            return Verdict(NOT, f"omega = {value:g}: {view.describe(value)} (no {name})")
        k = view.index(value)
        nx, ny = view.ds.sizes["x"], view.ds.sizes["y"]
        labels = view.cells["label"][k].reshape(nx, ny)
        mine = labels == a.label
        padded = np.pad(labels, 1, mode="edge")
        border = np.zeros_like(mine)
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            border |= padded[1 + dx:nx + 1 + dx, 1 + dy:ny + 1 + dy] != labels
        share = float((border & mine).sum() / mine.sum())
        parts, n = ndimage.label(mine)
        largest = float(np.bincount(parts.ravel())[1:].max() / mine.sum()) if n else 0.0
        evidence = (f"omega = {value:g}, {name} ({a.fraction:.0%} of the cells): {share:.0%} of its cells border "
                    f"another basin; {n} connected pieces, the largest {largest:.0%}")
        ok = share > 0.5 if shape == "sieve" else largest >= 0.9
        return Verdict(REPRODUCED if ok else NOT, evidence)

    return check


def _fraction_order(value: float, larger: str, smaller: str, majority: bool = False) -> Callable[[Context], Verdict]:
    def check(ctx: Context) -> Verdict:
        view = ctx.view("fig17_basins")
        a, b = _named(view, value, larger), _named(view, value, smaller)
        if a is None or b is None:
            return Verdict(NOT, f"omega = {value:g}: {view.describe(value)}")
        ok = a.fraction > b.fraction and (not majority or a.fraction > 0.5)
        return Verdict(REPRODUCED if ok else NOT, f"omega = {value:g}: {larger} {a.fraction:.0%}, {smaller} "
                       f"{b.fraction:.0%}")

    return check


def _p3_expands(ctx: Context) -> Verdict:
    view = ctx.view("fig17_basins")
    a, b = _named(view, 4.14, "P3"), _named(view, 4.02, "P3")
    if a is None or b is None:
        return Verdict(NOT, f"omega 4.14: {view.describe(4.14)}; omega 4.02: {view.describe(4.02)}")
    return Verdict(REPRODUCED if b.fraction > a.fraction else NOT,
                   f"P3 basin {a.fraction:.0%} at omega 4.14, {b.fraction:.0%} at 4.02")


def _small_omega(ctx: Context) -> Verdict:
    view = ctx.view("fig14_omega")
    low = np.sort(view.values)[:3]
    parts = [f"omega = {w:g}: {view.describe(float(w))}" for w in low]
    ok = all([a.name for a in view.main(float(w))] == ["P1"] and view.main(float(w))[0].dsr >= 1 - 1e-9
             for w in low)
    some = any("P1" in view.names[view.index(float(w))] for w in low)
    return Verdict(REPRODUCED if ok else PARTLY if some else NOT, "; ".join(parts))


def _first_incomplete(ctx: Context) -> Verdict:
    view = ctx.view("fig14_omega")
    ds = view.ds
    if "event_kind" not in ds:
        return Verdict(NOT, "no events stored")
    kinds = [str(x) for x in ds.event_kind.values]
    first = next((i for i, k in enumerate(kinds) if k == "incomplete"), None)
    if first is None:
        return Verdict(NOT, "no incomplete bifurcation along the scan")
    k = int(ds.event_scan.values[first])
    before, after = float(view.values[k - 1]), float(view.values[k])
    old = {a.response: a.name for a in view.attractors(before)}
    new = {a.response: a.name for a in view.attractors(after)}
    src = old.get(int(ds.event_response_from.values[first]), "?")
    dst = new.get(int(ds.event_response_to.values[first]), "?")
    evidence = f"first incomplete bifurcation between omega {before:g} and {after:g}: {src} -> {dst} (paper: P1 -> P5)"
    return Verdict(REPRODUCED if (src, dst) == ("P1", "P5") else PARTLY if src == "P1" else NOT, evidence)


def _counts(ctx: Context) -> Verdict:
    view = ctx.view("fig14_omega")
    ds = view.ds
    if "event_kind" not in ds:
        return Verdict(NOT, "no events stored")
    kinds = Counter(str(x) for x in ds.event_kind.values)
    branches = len(set(view.catalogue["branch"][view.catalogue["branch"] >= 0].tolist()))
    responses = len(set(view.catalogue["response"][view.catalogue["response"] >= 0].tolist()))
    got = (kinds.get("incomplete", 0), branches, kinds.get("complete", 0), responses)
    want = (6, 6, 16, 13)
    evidence = (f"{got[0]} incomplete bifurcations, {got[1]} branches, {got[2]} complete bifurcations, {got[3]} "
                f"responses (paper: 6, 6, 16, 13); grid {ds.sizes['x']} x {ds.sizes['y']}, {ds.sizes['scan']} omega values")
    if got == want:
        return Verdict(REPRODUCED, evidence)
    close = all(0.5 * w <= g <= 1.5 * w for g, w in zip(got, want))
    return Verdict(PARTLY if close else NOT, evidence)


def _periodic(value: float, names: tuple[str, ...] | str) -> tuple[tuple[float, int, int], ...]:
    """The periodic responses named at `value` (each name one distinct orbit) as (value,
    period, how many); chaos and quasi-periodic motion name none."""
    counts = Counter(int(n[1:]) for n in ((names,) if isinstance(names, str) else names) if n.startswith("P"))
    return tuple((value, p, k) for p, k in sorted(counts.items()))


def _claims() -> list[Claim]:
    c: list[Claim] = []
    add = lambda *a, **k: c.append(Claim(*a, **k))  # noqa: E731
    E = "fig10_eps"
    add("10-a", "4.1.1, Fig. 11a", "eps = 0.005: period-1 without gear separation or back-side contact", E,
        _response(E, 0.005, "P1", _no_separation, "DSR = 1"))
    add("10-b", "4.1.1, Fig. 11b", "eps = 0.02: period-1 with gear separation (the orbit crosses Pi_s)", E,
        _response(E, 0.02, "P1", _separation, "separation"), orbits=_periodic(0.02, "P1"))
    add("10-c", "4.1.1, Fig. 11c", "eps = 0.035: period-2 (after the period doubling B and the grazing C)", E,
        _response(E, 0.035, "P2"), orbits=_periodic(0.035, "P2"))
    add("10-d", "4.1.1, Fig. 11d", "eps = 0.06: chaos, the trajectory mainly in the separation region, DSR low", E,
        _response(E, 0.06, "chaotic", lambda a: a.dir > a.dsr, "DIR > DSR"))
    panels = ((0.16, "e", "P4", "period-4 with separation and back-side contact", _backside),
              (0.24, "f", "chaotic", "chaos again", None), (0.287, "g", "P2", "period-2", None),
              (0.31, "h", "quasi-periodic", "quasi-periodic (two closed curves on Pi_t, after the Hopf bifurcation H)", None),
              (0.37, "i", "P2", "period-2 (after I)", None), (0.39, "j", "P4", "period-4 (after J)", None),
              (0.414, "k", "chaotic", "chaos (after a short period-doubling cascade)", None),
              (0.42, "l", "P6", "period-6 (at K)", None), (0.435, "m", "P12", "period-12 (period doubling of P6)", None),
              (0.465, "n", "P8", "period-8", None), (0.495, "o", "P4", "period-4 (after M)", None))
    for eps, panel, name, text, extra in panels:
        add(f"10-{panel}", f"4.1.1, Fig. 11{panel}", f"eps = {eps:g}: {text}", E,
            _response(E, eps, name, extra, "back-side contact" if extra else ""), orbits=_periodic(eps, name))
    add("10-ABCD", "4.1.1, Fig. 10", "separation (A), period doubling (B), grazing (C) and chaos (D) follow in this "
        "order as eps grows: 0.005 < A <= 0.02, C <= 0.035, D <= 0.06 (Fig. 11a-d)", E, _order)
    add("10-Bmin", "4.1.1, Fig. 10c; Sect. 5", "DSR has a local minimum at the period doubling B", E,
        _dsr_extremum("B", "min"))
    add("10-Cmax", "4.1.1, Fig. 10c; Sect. 5", "DSR has a local maximum at the grazing C", E, _dsr_extremum("C", "max"))
    add("10-Ddrop", "4.1.1, Fig. 10c", "DSR drops sharply at D; DIR dominates; BDIR small (separation is the main "
        "cause of DIR)", E, _drop_at_d)
    add("10-E", "4.1.1, Fig. 10c", "DSR hardly changes along the period-4 window (E..F)", E, _p4_flat)
    add("10-MSE", "4.1.1; Sect. 5", "separation first, back-side contact later as eps grows; multi-state engagement "
        "lowers DSR", E, _backside_later)
    F = "fig12_F"
    add("12-a", "4.1.2, Figs. 12, 13a", "F = 0.28 (omega 1, eps 0.21): period-1, drive side only, DSR = 1", F,
        _drive_side_only)
    add("12-b", "4.1.2, Fig. 13b", "F = 0.245: period-1 with gear separation (past point A)", F,
        _response(F, 0.245, "P1", _separation, "separation"), orbits=_periodic(0.245, "P1"))
    add("12-c", "4.1.2, Fig. 13c", "F = 0.22: still period-1 after the period jump B, with separation", F,
        _response(F, 0.22, "P1", _separation, "separation"), orbits=_periodic(0.22, "P1"))
    add("12-d", "4.1.2, Fig. 13d", "F = 0.16: chaos with back-side contact (between C and D)", F,
        _response(F, 0.16, "chaotic", _backside, "back-side contact"))
    add("12-C", "4.1.2, Fig. 12", "as F decreases, chaos and back-side contact set in together (point C)", F,
        _chaos_with_backside)
    for value, panel in ((0.0465, "f"), (0.033, "g"), (0.03, "h"), (0.025, "e")):
        add(f"12-{panel}", f"4.1.2, Fig. 13{panel}", f"F = {value:g}: a stable periodic response with separation and "
            "back-side contact (small F: 'multi-state engagement persists')", F,
            _response(F, value, tuple(f"P{n}" for n in range(1, 33)), lambda a: a.dir > 0 and a.bdir > 0,
                      "separation and back-side contact"))
    add("12-trend", "4.1.2; Sect. 5", "decreasing F lowers DSR and raises BDIR", F, _f_trend)
    B = "fig17_basins"
    for value, panel, names, text in PANELS:
        add(f"16-{panel[-1]}", f"4.2, Fig. {panel}", f"omega = {value:g}: {text} coexist", B,
            _coexisting(B, value, names), orbits=_periodic(value, names))
    add("14-G1", "4.2, Figs. 14-15", "the first incomplete bifurcation (G1, decreasing omega) takes part of p1's basin "
        "to p5", "fig14_omega", _first_incomplete)
    add("14-count", "4.2, Fig. 15", "six incomplete bifurcations, six branches, sixteen complete bifurcations and "
        "thirteen responses over omega in (0.01, 5)", "fig14_omega", _counts)
    add("14-q1", "4.2, Fig. 14b", "small omega (left of S1): only q1, DSR = 1", "fig14_omega", _small_omega)
    add("14-DSR", "4.2", "DSR of p1 above that of q5 on Branch #1 (omega 4.08)", B, _compare(4.08, "P1", "P5", "DSR", True))
    add("16-amp-a", "4.2, Fig. 16a", "omega 4.4: p5 vibrates more strongly than p1", B,
        _compare(4.4, "P5", "P1", "amplitude", True))
    add("16-amp-b", "4.2, Fig. 16b", "omega 4.14: p3 vibrates more strongly than p5", B,
        _compare(4.14, "P3", "P5", "amplitude", True))
    add("16-amp-d", "4.2, Fig. 16d", "omega 4.02: the chaos has a smaller amplitude than p3", B,
        _compare(4.02, "chaotic", "P3", "amplitude", False))
    add("16-amp-o", "4.2, Fig. 16o", "omega 0.82: r2's amplitude is much larger than q1's", B,
        _compare(0.82, "P2", "P1", "amplitude", True))
    add("16-dsr-o", "4.2, Fig. 16o", "omega 0.82: r2's DSR is relatively small (below q1's)", B,
        _compare(0.82, "P2", "P1", "DSR", False))
    add("17-a", "4.2, Fig. 17a", "omega 4.4: the basins of p1 and p5 are sieve-shaped", B, _basin_shape(4.4, "P5", "sieve"))
    add("17-b", "4.2, Fig. 17b", "omega 4.14: p3's basin is continuous", B, _basin_shape(4.14, "P3", "continuous"))
    add("17-c", "4.2, Fig. 17c", "p3's basin grows from omega 4.14 to 4.02", B, _p3_expands)
    add("17-d", "4.2, Fig. 17d", "omega 3.65: p2's basin is larger than p3's", B, _fraction_order(3.65, "P2", "P3"))
    add("17-e", "4.2, Fig. 17e", "omega 3.5: the chaotic basin is larger than p3's", B,
        _fraction_order(3.5, "chaotic", "P3"))
    add("17-f", "4.2, Fig. 17f", "omega 3.2: p6 holds most initial values, more than p3", B,
        _fraction_order(3.2, "P6", "P3", majority=True))
    add("17-k", "4.2, Fig. 17k", "omega 0.82: the basins of q1 and r2 are continuous", B,
        _basin_shape(0.82, "P2", "continuous"))
    return c


CLAIMS = _claims()
