"""Figures of study queries (matplotlib, Agg), shared by the PNG/SVG/PDF endpoints and the
browser page (which draws basin maps itself from the same colours: `branch_color`).

Colours are keyed by attractor *branch* (an attractor followed along the scan), never by
the order labels appear in one slice, so one colour is one response across the whole scan.
The branch palette is Paul Tol's "muted" qualitative scheme (colour-blind safe); unbounded,
not converged (undetermined) and not computed have reserved colours outside it.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap, to_rgb  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from worker.attractors import (LABEL_DISPLAY, MOTION_NAMES, NOT_COMPUTED_LABEL, UNBOUNDED_LABEL,  # noqa: E402
                               UNDETERMINED_LABEL, Motion, attractor_name)

PALETTE = ("#CC6677", "#332288", "#DDCC77", "#117733", "#88CCEE", "#882255", "#44AA99", "#999933", "#AA4499")
RESERVED = {label: (LABEL_DISPLAY[label], color) for label, color in
            ((NOT_COMPUTED_LABEL, "#EEEEEE"), (UNBOUNDED_LABEL, "#000000"), (UNDETERMINED_LABEL, "#8C8C8C"))}
UNLABELLED = "#BBBBBB"  # computed, not yet matched to a branch (a running study)
MOTION = {int(m): name for m, name in MOTION_NAMES.items()}
MOTION_COLOR = {Motion.UNDETERMINED: "#8C8C8C", Motion.PERIODIC: "#4477AA", Motion.QUASIPERIODIC: "#228833",
                Motion.CHAOTIC: "#EE6677", Motion.UNBOUNDED: "#000000"}
FORMATS = {"png": "image/png", "svg": "image/svg+xml", "pdf": "application/pdf"}

plt.rcParams.update({"font.size": 9, "axes.titlesize": 9.5, "axes.labelsize": 9, "legend.fontsize": 7.5,
                     "figure.constrained_layout.use": True})


def branch_color(branch: int) -> str:
    if branch < 0:
        return RESERVED.get(branch, ("", UNLABELLED))[1]
    return PALETTE[branch % len(PALETTE)]


def response_name(a: dict) -> str:
    return attractor_name(a.get("motion", -1), a.get("period", 0))


def _ticks(ax) -> None:
    # at most ~6 labels an axis, so that they never collide even on narrow figures
    ax.xaxis.set_major_locator(MaxNLocator(6))
    ax.yaxis.set_major_locator(MaxNLocator(6))


def _save(fig, fmt: str = "png", dpi: int = 150) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight", metadata=None if fmt != "png" else {"Software": None})
    plt.close(fig)
    return buf.getvalue()


def title(what: str, scan_name: str, value: float | None = None, others: dict | None = None) -> str:
    head = f"{what} at {scan_name} = {value:g}" if value is not None else what
    if others:
        head += "\n" + ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in others.items())
    return head


def basin(labels: np.ndarray, x: np.ndarray, y: np.ndarray, catalogue: list[dict], points: dict[int, np.ndarray],
          x_name: str, y_name: str, heading: str, fmt: str = "png", dpi: int = 150) -> bytes:
    """Basin map: cells coloured by the branch of their attractor, the attractors' Poincare
    points marked (x, y in grid coordinates where the grid axes are stored coordinates)."""
    by_label = {int(a["label"]): a for a in catalogue}
    present = sorted(set(np.unique(labels).tolist()))
    colors = []
    for v in present:
        colors.append(branch_color(by_label[v]["branch"]) if v in by_label and by_label[v].get("branch", -1) >= 0
                      else branch_color(v) if v < 0 else UNLABELLED)
    index = np.searchsorted(present, labels)
    fig, ax = plt.subplots(figsize=(5.8, 4.2))
    ax.pcolormesh(x, y, index.T, cmap=ListedColormap(colors), vmin=-0.5, vmax=len(present) - 0.5, shading="nearest")
    handles = []
    for v, c in zip(present, colors):
        a = by_label.get(v)
        if v < 0:
            name = RESERVED.get(v, ("?",))[0]
        else:
            name = f"branch {a['branch']}: {response_name(a)}" if a and a.get("branch", -1) >= 0 else f"label {v}"
            if a:
                name += f" ({a['fraction']:.0%}, DSR {a['dsr']:.2f})" if a.get("dsr") is not None else ""
        handles.append(Patch(facecolor=c, edgecolor="0.4", label=name))
    for v, pts in points.items():
        pts = pts[np.isfinite(pts).all(axis=1)]
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], "o", ms=6, mfc="white", mec="black", mew=1.2, zorder=3)
    if points:
        handles.append(Line2D([], [], ls="", marker="o", mfc="white", mec="black", label="attractor (Poincare points)"))
    ax.set_xlim(x.min() - 0.5 * _step(x), x.max() + 0.5 * _step(x))
    ax.set_ylim(y.min() - 0.5 * _step(y), y.max() + 0.5 * _step(y))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    ax.set_title(heading)
    _ticks(ax)
    return _save(fig, fmt, dpi)


def _step(v: np.ndarray) -> float:
    return float(np.min(np.diff(v))) if len(v) > 1 else 1.0


def bifurcation(scan: np.ndarray, xs: np.ndarray, ys: np.ndarray, branch: np.ndarray, motion: np.ndarray,
                scan_name: str, coord: str, heading: str, fmt: str = "png", dpi: int = 150) -> bytes:
    """Poincare points along the scan, top coloured by branch, bottom by motion class."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.6), sharex=True)
    ms = 4.0 if len(np.unique(xs)) < 40 else 1.6  # few scan values: points a reader can see
    for b in np.unique(branch):
        sel = branch == b
        top.plot(xs[sel], ys[sel], ".", ms=ms, color=branch_color(int(b)), rasterized=True)
    for m in np.unique(motion):
        sel = motion == m
        bottom.plot(xs[sel], ys[sel], ".", ms=ms, color=MOTION_COLOR.get(int(m), "#BBBBBB"), rasterized=True)
    bs = [int(b) for b in np.unique(branch)]
    top.legend(handles=[Line2D([], [], ls="", marker="o", color=branch_color(b),
                               label=f"branch {b}" if b >= 0 else RESERVED.get(b, ("unlabelled",))[0])
                        for b in bs[:16]], loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False,
               title="by branch" + (f" ({len(bs)}, 16 shown)" if len(bs) > 16 else ""))
    bottom.legend(handles=[Line2D([], [], ls="", marker="o", color=MOTION_COLOR[m], label=MOTION[m])
                           for m in sorted({int(m) for m in np.unique(motion)} & set(MOTION))],
                  loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False, title="by motion")
    for ax in (top, bottom):
        ax.set_ylabel(coord)
        ax.ticklabel_format(axis="y", useOffset=False)  # "+1.097" offsets hide the values
        if len(ys) and np.ptp(ys) < 1e-3:  # one fixed point: a readable window around it
            ax.set_ylim(float(np.mean(ys)) - 0.05, float(np.mean(ys)) + 0.05)
        _ticks(ax)
    bottom.set_xlabel(scan_name)
    if len(scan):
        bottom.set_xlim(min(scan), max(scan))
    top.set_title(heading)
    return _save(fig, fmt, dpi)


def fractions(scan: np.ndarray, table: dict[int, np.ndarray], reserved: dict[int, np.ndarray], scan_name: str,
              heading: str, fmt: str = "png", dpi: int = 150, errors: dict[int, np.ndarray] | None = None,
              reserved_errors: dict[int, np.ndarray] | None = None) -> bytes:
    """Basin fractions along the scan. With standard errors (the default of the service): one
    curve a branch and reserved state with a +-1 s.e. band and +-2 s.e. error bars (the
    fractions are estimates from N initial values); without: stacked bands."""
    order = np.argsort(scan)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    names = [f"branch {b}" for b in table] + [RESERVED[r][0] for r in reserved]
    stack = [table[b][order] for b in table] + [reserved[r][order] for r in reserved]
    colors = [branch_color(b) for b in table] + [RESERVED[r][1] for r in reserved]
    if errors is not None:
        errs = [errors.get(b, np.zeros_like(table[b]))[order] for b in table]
        errs += [(reserved_errors or {}).get(r, np.zeros_like(reserved[r]))[order] for r in reserved]
        x = scan[order]
        for f, e, c, name in zip(stack, errs, colors, names):
            e = np.nan_to_num(e)
            ax.fill_between(x, np.clip(f - e, 0, 1), np.clip(f + e, 0, 1), color=c, alpha=0.25, lw=0, step=None)
            ax.errorbar(x, f, yerr=2 * e, fmt="o-", ms=3, lw=1.1, capsize=2.5, elinewidth=0.8, color=c, label=name)
        ax.set_ylim(-0.02, 1.02)
    elif stack:
        ax.stackplot(scan[order], *stack, colors=colors, labels=names, edgecolor="white", linewidth=0.3, step=None)
        ax.set_ylim(0, 1)
    ax.set_xlim(scan.min(), scan.max()) if len(scan) > 1 else None
    ax.set_xlabel(scan_name)
    ax.set_ylabel("basin fraction" + (" (band: +-1 s.e., bars: +-2 s.e.)" if errors is not None else ""))
    ax.set_title(heading)
    handles = [Patch(facecolor=c, edgecolor="0.4", label=n) for c, n in zip(colors, names)][:20]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    _ticks(ax)
    return _save(fig, fmt, dpi)


def samples(points: np.ndarray, branch: np.ndarray, x_name: str, y_name: str, heading: str, fmt: str = "png",
            dpi: int = 150) -> bytes:
    """Sampled initial values projected onto two state coordinates, coloured by the branch
    of the attractor each one reaches: where in state space each basin lies."""
    fig, ax = plt.subplots(figsize=(5.8, 4.2))
    handles = []
    for b in np.unique(branch):
        sel = branch == b
        c = branch_color(int(b))
        ax.plot(points[sel, 0], points[sel, 1], "o", ms=3 if len(points) < 2000 else 1.5, color=c, alpha=0.8,
                mec="none", rasterized=True)
        name = RESERVED[int(b)][0] if int(b) in RESERVED else (f"branch {int(b)}" if b >= 0 else "unlabelled")
        handles.append(Line2D([], [], ls="", marker="o", color=c, label=f"{name} ({sel.sum()})"))
    ax.legend(handles=handles[:20], loc="upper left", bbox_to_anchor=(1.02, 1), frameon=False)
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    ax.set_title(heading)
    _ticks(ax)
    return _save(fig, fmt, dpi)


def rates(scan: np.ndarray, curves: dict[str, dict[int, np.ndarray]], means: dict[str, np.ndarray], scan_name: str,
          heading: str, fmt: str = "png", dpi: int = 150) -> bytes:
    """DSR, DIR and BDIR of every branch along the scan, with the mean over initial values."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 6.4), sharex=True)
    order = np.argsort(scan)
    for ax, name in zip(axes, ("dsr", "dir", "bdir")):
        for b, c in curves.get(name, {}).items():
            ax.plot(scan[order], c[order], "o-", ms=2.5, lw=0.8, color=branch_color(b))
        ax.plot(scan[order], means[name][order], "-", color="black", lw=1.2)
        ax.set_ylabel(name.upper())
        ax.set_ylim(-0.03, 1.03)
        _ticks(ax)
    bs = list(curves.get("dsr", {}))
    handles = [Line2D([], [], color="black", label="mean over initial values")]
    handles += [Line2D([], [], marker="o", color=branch_color(b), label=f"branch {b}") for b in bs[:24]]
    axes[0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False,
                   title=f"{len(bs)} branches" + (", 24 shown" if len(bs) > 24 else ""))
    axes[-1].set_xlabel(scan_name)
    axes[0].set_title(heading)
    return _save(fig, fmt, dpi)


EVENT_STYLE = {"complete": dict(marker="*", ms=11, mfc="black", ls="-"),
               "incomplete": dict(marker="*", ms=11, mfc="white", ls="--"),
               "new": dict(marker="^", ms=7, mfc="white", ls=":")}


def branches(scan: np.ndarray, nodes: list[dict], events: list[dict], scan_name: str, heading: str,
             fmt: str = "png", dpi: int = 150) -> bytes:
    """Fig. 15-style branch diagram: every response a node at its scan value on its branch's
    lane, labelled by its motion, and the bifurcation events between lanes (complete
    bifurcations filled, incomplete hollow and dashed, new responses as triangles)."""
    lanes = sorted({int(n["branch"]) for n in nodes if n["branch"] >= 0})
    row = {b: i for i, b in enumerate(lanes)}
    fig, ax = plt.subplots(figsize=(7.5, max(2.4, 0.45 * len(lanes) + 1.4)))
    for b in lanes:
        mine = sorted((n for n in nodes if n["branch"] == b), key=lambda n: n["scan"])
        xs = [n["scan"] for n in mine]
        ax.plot(xs, [row[b]] * len(xs), "-", color=branch_color(b), lw=2, alpha=0.6, zorder=1)
        ax.scatter(xs, [row[b]] * len(xs), s=28, color=branch_color(b), edgecolor="black", lw=0.5, zorder=2)
        # the response's name where it changes along the lane (P1 -> P2 at a period doubling)
        last = None
        for n in mine:
            name = response_name(n)
            if name != last:
                ax.annotate(name, (n["scan"], row[b]), textcoords="offset points", xytext=(0, 6), ha="center",
                            fontsize=7)
                last = name
    seen = set()
    for e in events:
        kind = e.get("kind")
        if kind not in EVENT_STYLE:
            continue
        style = EVENT_STYLE[kind]
        b0, b1 = e.get("branch_from", -1), e.get("branch_to", -1)
        y1 = row.get(b1, row.get(b0))
        y0 = row.get(b0, y1)
        if y1 is None:
            continue
        x0, x1 = e.get("scan_before", e["scan"]), e.get("scan_after", e["scan"])
        ax.plot([x0, x1], [y0, y1], color="black", lw=1, ls=style["ls"], zorder=3)
        ax.plot([x1], [y1], marker=style["marker"], ms=style["ms"], mfc=style["mfc"], mec="black", ls="", zorder=4)
        ax.annotate(str(e.get("type", "")), (x1, y1), textcoords="offset points", xytext=(0, -12), ha="center",
                    fontsize=6.5, color="0.25")
        seen.add(kind)
    ax.set_yticks(range(len(lanes)), [f"branch {b}" for b in lanes])
    ax.set_ylim(-0.7, max(len(lanes) - 0.3, 0.7))
    ax.set_xlabel(scan_name)
    if len(scan) > 1:
        pad = 0.03 * (scan.max() - scan.min())
        ax.set_xlim(scan.min() - pad, scan.max() + pad)
    ax.xaxis.set_major_locator(MaxNLocator(7))
    handles = [Line2D([], [], marker=EVENT_STYLE[k]["marker"], mfc=EVENT_STYLE[k]["mfc"], mec="black", color="black",
                      ls=EVENT_STYLE[k]["ls"], label=f"{k} bifurcation" if k != "new" else "new response")
               for k in ("complete", "incomplete", "new") if k in seen]
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    ax.set_title(heading)
    return _save(fig, fmt, dpi)


def trajectory(t: np.ndarray, x: np.ndarray, v: np.ndarray, px: np.ndarray, pv: np.ndarray, backlash: float,
               heading: str, fmt: str = "png", dpi: int = 150, evidence: str = "",
               transient: dict | None = None, capture: int | None = None) -> bytes:
    """Phase portrait with the Poincare points and the time history of x_s1 on the stored
    attractor; with `transient`, a third panel: x_s1 at t = k T from t = 0, the capture
    point marked."""
    panels = 3 if transient is not None else 2
    fig, axes = plt.subplots(1, panels, figsize=(8.4 + 3.6 * (panels - 2), 3.8),
                             gridspec_kw={"width_ratios": [1, 1.4] + [1.4] * (panels - 2)})
    left, right = axes[0], axes[1]
    if len(x):
        left.plot(x, v, "-", lw=0.7, color="#4477AA")
        left.plot(px, pv, "o", ms=6, mfc="white", mec="#CC3311", mew=1.5, label="Poincare points", zorder=3)
        right.plot(t, x, "-", lw=0.7, color="#4477AA")
        # a sliver (small amplitude around the backlash) still gets a readable aspect: pad the
        # narrow axis to a share of the wide one
        span_x, span_v = np.ptp(x) or 1.0, np.ptp(v) or 1.0
        left.set_xlim(x.min() - 0.08 * span_x, x.max() + 0.08 * span_x)
        left.set_ylim(v.min() - 0.08 * span_v, v.max() + 0.08 * span_v)
        left.legend(frameon=False, loc="best")
    for d in (-backlash, backlash):
        left.axvline(d, color="gray", lw=0.8, ls="--")
        right.axhline(d, color="gray", lw=0.8, ls="--")
    left.set_xlabel("x_s1")
    left.set_ylabel("v_s1 = dx_s1/dt")
    right.set_xlabel("t (dimensionless time)")
    right.set_ylabel("x_s1")
    if transient is not None:
        ax = axes[2]
        k = np.concatenate([[0], np.asarray(transient["period"])])
        xs = np.concatenate([[transient["x_s1_0"]], np.asarray(transient["x_s1"])])
        ax.plot(k, xs, ".", ms=1.5, color="#4477AA", label="x_s1 at t = k T (replayed)")
        if capture is not None:
            ax.axvline(capture, color="#CC3311", lw=1.2, label=f"captured at period {capture}")
        for d in (-backlash, backlash):
            ax.axhline(d, color="gray", lw=0.8, ls="--")
        ax.set_xlabel("period k")
        ax.set_ylabel("x_s1 (Poincare points)")
        ax.legend(frameon=False, loc="best", fontsize=8)
    for ax in axes:
        _ticks(ax)
    fig.suptitle(heading + (f"\n{evidence}" if evidence else ""), fontsize=9.5)
    return _save(fig, fmt, dpi)


def sections(scan: np.ndarray, crossings: dict[str, tuple[np.ndarray, np.ndarray]], scan_name: str,
             heading: str, fmt: str = "png", dpi: int = 150) -> bytes:
    """Multi-section bifurcation diagram (Figs. 10b/12b): v_s1 at every crossing of Pi_s
    (x_s1 = D1) and Pi_b (x_s1 = -D1) along the scan."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for (name, (where, v)), color in zip(crossings.items(), ("#117733", "#CC6677")):
        ax.plot(where, v, ".", ms=1.6, color=color, alpha=0.8, rasterized=True)
        ax.plot([], [], "s", color=color, label=name)
    ax.set_xlabel(scan_name)
    ax.set_ylabel("v_s1 at the crossing")
    ax.set_title(heading)
    ax.legend(frameon=False)
    if len(scan) > 1:
        ax.set_xlim(min(scan), max(scan))
    _ticks(ax)
    return _save(fig, fmt, dpi)


def hex_rgb(color: str) -> tuple[float, float, float]:
    return to_rgb(color)


def survival(times: np.ndarray, curves: np.ndarray, scan: np.ndarray, kappa: np.ndarray, start: float,
             scan_name: str, heading: str, fmt: str = "png", dpi: int = 150, most: int = 6) -> bytes:
    """Survival curves S(t) (share of cells not yet captured) on a log axis, one per scan
    value (at most `most`, evenly chosen among those with cells left after `start`), each
    with its fit S(start) exp(-kappa (t - start)) dashed; the scan values' kappa on the right."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(8.6, 3.8), gridspec_kw={"width_ratios": [1.5, 1]})
    i0 = int(np.searchsorted(times, start))
    alive = np.flatnonzero(np.isfinite(curves[:, min(i0, curves.shape[1] - 1)])
                           & (np.nan_to_num(curves[:, min(i0, curves.shape[1] - 1)]) > 0))
    shown = alive[np.unique(np.linspace(0, len(alive) - 1, min(most, len(alive))).round().astype(int))] \
        if len(alive) else alive
    for n, k in enumerate(shown):
        color = PALETTE[n % len(PALETTE)]
        ok = np.isfinite(curves[k]) & (curves[k] > 0)
        left.step(times[ok], curves[k][ok], where="post", color=color, lw=1.2, label=f"{scan_name} = {scan[k]:g}")
        if np.isfinite(kappa[k]) and kappa[k] > 0 and i0 < len(times):
            t = times[i0:]
            fit = curves[k][i0] * np.exp(-kappa[k] * (t - times[i0]))
            left.plot(t, fit, "--", color=color, lw=0.9)
    left.set_yscale("log")
    left.axvline(start, color="gray", lw=0.8, ls=":")
    left.set_xlabel("t (periods)")
    left.set_ylabel("share of cells not yet captured, S(t)")
    if len(shown):
        left.legend(frameon=False, loc="lower left", fontsize=7)
    ok = np.isfinite(kappa) & (kappa > 0)
    right.semilogy(scan[ok], kappa[ok], "o", ms=3.5, color="#332288")
    right.set_xlabel(scan_name)
    right.set_ylabel("escape rate kappa (1/period)")
    margin = 0.04 * (np.ptp(scan) or 1.0)
    right.set_xlim(scan.min() - margin, scan.max() + margin)
    _ticks(left)
    right.xaxis.set_major_locator(MaxNLocator(5))
    fig.suptitle(heading, fontsize=9.5)
    return _save(fig, fmt, dpi)


def lifetime(times: np.ndarray, captured: np.ndarray, x: np.ndarray, y: np.ndarray, x_name: str, y_name: str,
             heading: str, fmt: str = "png", dpi: int = 150) -> bytes:
    """Transient-lifetime map: periods before capture in log colour; cells never captured
    within their time are hatched grey (their time is a lower bound)."""
    from matplotlib.colors import LogNorm

    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    shown = np.where(captured, times, np.nan).astype(float)
    finite = shown[np.isfinite(shown) & (shown > 0)]
    norm = LogNorm(vmin=max(1.0, finite.min()), vmax=max(2.0, finite.max())) if finite.size else None
    mesh = ax.pcolormesh(x, y, shown.T, cmap="viridis", norm=norm, shading="nearest")
    left = np.where(captured, np.nan, 1.0)
    if np.isfinite(left).any():
        ax.pcolormesh(x, y, left.T, cmap=ListedColormap(["#BBBBBB"]), shading="nearest", hatch="//")
    fig.colorbar(mesh, ax=ax, label="periods before capture")
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    ax.legend(handles=[Patch(facecolor="#BBBBBB", hatch="//", label="not captured within its time")],
              loc="upper left", bbox_to_anchor=(0, -0.14), frameon=False)
    _ticks(ax)
    ax.set_title(heading)
    return _save(fig, fmt, dpi)


KIND_MARKERS = {"fold": ("o", "#CC3311"), "branch-point": ("s", "#EE7733"), "period-doubling": ("D", "#0077BB"),
                "neimark-sacker": ("^", "#009988"), "grazing": ("v", "#AA3377"), "contact-sequence": (".", "#555555")}


Y_RANGES = ("branches", "grid")


def branch_limits(oc: dict, margin: float = 0.12) -> tuple[float, float] | None:
    """The y-range of the continued branches' cycle points and located points, widened by
    `margin` of their span on each side (a flat branch gets a span of 5 % of its level)."""
    ys = np.concatenate([np.ravel(oc["cycle_x_s1"]), np.ravel(oc["bifurcation_state"][:, :1])])
    ys = ys[np.isfinite(ys)]
    if not ys.size:
        return None
    lo, hi = float(ys.min()), float(ys.max())
    span = max(hi - lo, 0.05 * max(abs(lo), abs(hi), 1e-3))
    return lo - margin * span, hi + margin * span


def continued_branches(grid_scan: np.ndarray, grid_values: np.ndarray, oc: dict, scan_name: str, heading: str,
                       fmt: str = "png", dpi: int = 150, y_range: str = "branches") -> bytes:
    """Top: the grid study's Poincare points x_s1 (grey) with the continued branches on top
    (every cycle point; stable solid, unstable dashed) and the located points by type.
    Bottom: the largest |multiplier| along each branch (log), the unit circle dotted.
    y_range "branches" (default) fits the top panel to the continued branches, so that a
    chaotic grid's spread does not squeeze them (the grid points outside are counted in the
    panel); "grid" shows every grid point."""
    if y_range not in Y_RANGES:
        raise ValueError(f"y_range: one of {Y_RANGES}, got {y_range!r}")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6.2), sharex=True, height_ratios=(3, 2))
    top.plot(grid_scan, grid_values, ".", ms=1.6, color="#BBBBBB", rasterized=True, label="grid study")
    branch = oc["point_branch"]
    for b in np.unique(branch):
        sel = np.nonzero(branch == b)[0]
        color = branch_color(int(b))
        lam, stable, cyc = oc["value"][sel], oc["stable"][sel], oc["cycle_x_s1"][sel]
        for j in range(cyc.shape[1]):
            y = cyc[:, j]
            if not np.isfinite(y).any():
                continue
            for flag, ls in ((True, "-"), (False, "--")):
                yy = np.where(stable == flag, y, np.nan)
                # join a run to its neighbour so that a change of stability leaves no gap
                edge = np.nonzero(np.diff(stable.astype(int)))[0]
                for e in edge:
                    yy[e + (1 if stable[e] != flag else 0)] = y[e + (1 if stable[e] != flag else 0)]
                top.plot(lam, yy, ls, lw=1.2, color=color)
        bottom.semilogy(lam, oc["spectral_radius"][sel], "-", lw=1.1, color=color,
                        label=f"branch {int(b)} (P{int(oc['branch_period'][int(b)])})")
    for kind, (marker, color) in KIND_MARKERS.items():
        sel = oc["bifurcation_type"] == kind
        if sel.any():
            top.plot(oc["bifurcation_value"][sel], oc["bifurcation_state"][sel, 0], marker, ms=6, mfc="none",
                     mew=1.4, color=color, ls="", label=kind)
            bottom.plot(oc["bifurcation_value"][sel], np.ones(int(sel.sum())), marker, ms=6, mfc="none", mew=1.4,
                        color=color, ls="")
    top.plot([], [], "-", color="#333333", label="stable")
    top.plot([], [], "--", color="#333333", label="unstable")
    limits = branch_limits(oc) if y_range == "branches" else None
    if limits is not None:
        top.set_ylim(*limits)
        finite = np.isfinite(grid_values)
        outside = int((finite & ((grid_values < limits[0]) | (grid_values > limits[1]))).sum())
        if outside:
            top.text(0.99, 0.02, f"{outside} of {int(finite.sum())} grid points outside this range (y_range=grid)",
                     transform=top.transAxes, ha="right", va="bottom", fontsize=7, color="#777777")
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False)
    bottom.axhline(1.0, ls=":", color="#333333", lw=0.8)
    top.set_ylabel("x_s1 at t = kT")
    bottom.set_ylabel("largest |multiplier|")
    bottom.set_xlabel(scan_name)
    if len(grid_scan):
        bottom.set_xlim(min(grid_scan), max(grid_scan))
    top.set_title(heading)
    for ax in (top, bottom):
        _ticks(ax)
    return _save(fig, fmt, dpi)


def continued_curves(oc: dict, scan_name: str, heading: str, fmt: str = "png", dpi: int = 150) -> bytes:
    """The two-parameter curves: the scan parameter against the second one, by kind."""
    fig, ax = plt.subplots(figsize=(6, 4.5))
    names = oc.get("curve_parameters", [])
    for c in range(len(oc["curve_type"])):
        sel = oc["curve_point_curve"] == c
        kind = str(oc["curve_type"][c])
        marker, color = KIND_MARKERS.get(kind, (".", "#333333"))
        ax.plot(oc["curve_value"][sel], oc["curve_value2"][sel], "-", color=color, lw=1.3,
                label=f"{kind} ({names[c] if c < len(names) else ''})")
    ax.set_xlabel(scan_name)
    ax.set_ylabel(" / ".join(sorted(set(names))) or "second parameter")
    ax.legend(frameon=False)
    ax.set_title(heading)
    _ticks(ax)
    return _save(fig, fmt, dpi)
