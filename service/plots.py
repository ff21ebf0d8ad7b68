"""PNG plots of study queries (matplotlib, Agg backend)."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

MOTION = {0: "undetermined", 1: "P", 2: "quasi-periodic", 3: "chaos", 4: "unbounded"}


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


SPECIAL = {-1: ("not computed", (0.85, 0.85, 0.85)), -2: ("unbounded", (0.0, 0.0, 0.0)),
           -3: ("undetermined (not converged)", (1.0, 1.0, 1.0))}


def basin_png(labels, catalogue: list[dict], x_name: str, y_name: str) -> bytes:
    values = np.asarray(labels.values)
    present = sorted(set(values.ravel().tolist()))
    colors = plt.get_cmap("tab20").colors
    cmap = ListedColormap([colors[i % len(colors)] if v >= 0 else SPECIAL.get(v, ("", (0, 0, 0)))[1]
                           for i, v in enumerate(present)])
    index = np.searchsorted(present, values)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.pcolormesh(labels.x.values, labels.y.values, index.T, cmap=cmap, vmin=-0.5, vmax=len(present) - 0.5,
                  shading="nearest")
    by_label = {int(a["label"]): a for a in catalogue}
    handles = []
    for i, v in enumerate(present):
        a = by_label.get(int(v))
        name = SPECIAL.get(v, ("?",))[0] if v < 0 else (f"{v}: period-{a['period']}" if a and a["motion"] == 1
                                                        else f"{v}: {MOTION.get(a['motion'], '?') if a else '?'}")
        if a:
            name += f" ({a['fraction']:.0%}, DSR {a['dsr']:.2f})"
        handles.append(plt.Rectangle((0, 0), 1, 1, facecolor=cmap(i), edgecolor="0.5", label=name))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1), fontsize=8, frameon=False)
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    ax.set_title(f"basins of attraction at scan = {float(labels.scan):g}")
    return _png(fig)


def bifurcation_png(points, scan_name: str, coord: str) -> bytes:
    fig, ax = plt.subplots(figsize=(7, 4))
    pts = np.asarray(points.values)
    scan = points.scan.values
    flat = pts.reshape(pts.shape[0], -1)
    ax.plot(np.repeat(scan, flat.shape[1]), flat.ravel(), ",", color="k", alpha=0.6)
    ax.set_xlabel(scan_name)
    ax.set_ylabel(coord)
    ax.set_title("bifurcation diagram (Poincare points, all initial values)" if pts.ndim > 2 else "bifurcation diagram")
    return _png(fig)


def dsr_png(scan: np.ndarray, mean: np.ndarray, branches: dict, scan_name: str) -> bytes:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for b, curve in branches.items():
        ax.plot(scan, curve, ".", ms=3, label=f"branch {b}")
    ax.plot(scan, mean, "k-", lw=1, label="mean over initial values")
    ax.set_xlabel(scan_name)
    ax.set_ylabel("DSR")
    ax.set_ylim(-0.02, 1.02)
    if len(branches) <= 12:
        ax.legend(fontsize=7, frameon=False, ncol=2)
    return _png(fig)


def phase_png(x: np.ndarray, v: np.ndarray, px: np.ndarray, pv: np.ndarray, backlash: float, title: str) -> bytes:
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(x, v, "-", lw=0.6, color="tab:blue")
    ax.plot(px, pv, "x", color="red", ms=7, label="Poincare points")
    for d in (-backlash, backlash):
        ax.axvline(d, color="gray", lw=0.8, ls="--")
    ax.set_xlabel("x_s1")
    ax.set_ylabel("x_s1'")
    ax.set_title(title)
    ax.legend(fontsize=8, frameon=False)
    return _png(fig)


def sections_png(scan: np.ndarray, crossings: dict[str, tuple[np.ndarray, np.ndarray]], scan_name: str) -> bytes:
    """Multi-section bifurcation diagram (Figs. 10b/12b): v_s1 at every crossing of Pi_s
    (x_s1 = D1) and Pi_b (x_s1 = -D1) along the scan."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for (name, (where, v)), color in zip(crossings.items(), ("tab:green", "tab:orange")):
        ax.plot(where, v, ",", color=color, alpha=0.7)
        ax.plot([], [], "s", color=color, label=name)
    ax.set_xlabel(scan_name)
    ax.set_ylabel("x_s1' at the crossing")
    ax.set_title("crossings of the sections Pi_s and Pi_b")
    ax.legend(fontsize=8, frameon=False)
    if len(scan):
        ax.set_xlim(min(scan), max(scan))
    return _png(fig)
