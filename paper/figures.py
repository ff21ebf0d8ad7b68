"""The report's figures: the service's own plots of each study, plus panel grids of phase
portraits (Figs. 11, 13, 16) that no single endpoint draws."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .model import orbit_portrait

from figures import MaxNLocator, Output, branch_color, plt
from figures.style import _save
from service import render
from .evidence import StudyView

DPI = 90


def portrait_periods(a) -> int:
    return max(4, 2 * a.period) if a.motion == 1 else 40


def portraits(view: StudyView, values: list[float], heading: str, path: Path, labels: list[str],
              portrait=orbit_portrait) -> list[dict]:
    """A grid of phase portraits x_s1 - x_s1' with Poincare points: at each value every
    attractor reached from >= 1 % of the initial values, in the branch colours."""
    n = len(values)
    cols = min(5, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.4 * rows), squeeze=False)
    drawn = []
    for ax, value, panel in zip(axes.ravel(), values, labels):
        found = view.main(value) if value in view.values else []
        for a in found:
            if a.state.size == 0 or not np.isfinite(a.state).all():
                continue
            p = portrait(view.spec, value, a.state, portrait_periods(a))
            color = branch_color(a.branch)
            ax.plot(p["x_s1"], p["v_s1"], "-", lw=0.5, color=color, rasterized=True)
            ax.plot(p["px"], p["pv"], "x", ms=4, color="#CC3311", mew=1.0, zorder=3)
            ax.plot([], [], "-", color=color, label=f"{a.name} {a.fraction:.0%}")
            drawn.append({"value": value, "name": a.name, "amplitude": p["amplitude"]})
        lo, hi = ax.get_xlim()
        for x in (-view.backlash, view.backlash):
            if lo - 0.5 * (hi - lo) <= x <= hi + 0.5 * (hi - lo):  # a far line would squeeze the portrait
                ax.axvline(x, color="gray", lw=0.6, ls="--")
        ax.set_title(f"({panel}) {view.scan_name} = {value:g}", fontsize=8)
        if found:
            ax.legend(frameon=False, fontsize=6, loc="upper right")
        ax.tick_params(labelsize=6)
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.yaxis.set_major_locator(MaxNLocator(4))
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(heading + "  (x: Poincare points; dashed: x_s1 = +-D1)", fontsize=9)
    path.write_bytes(_save(fig, Output("png", DPI)))
    return drawn


def study_figures(view: StudyView, out: Path, stem: str, which: tuple[str, ...]) -> dict[str, str]:
    """The service's plots of one study, as PNG files `stem-<kind>.png` under `out`."""
    store, spec = str(view.path), view.spec
    made = {}
    out_png = Output("png", DPI)
    draw = {"bifurcation": lambda: render.bifurcation_plot(store, spec, "x_s1", None, None, out_png),
            "sections": lambda: render.sections_plot(store, spec, out_png),
            "rates": lambda: render.rates_plot(store, spec, out_png),
            "fractions": lambda: render.fractions_plot(store, spec, out_png),
            "branches": lambda: render.branches_plot(store, spec, out_png)}
    for kind in which:
        path = out / f"{stem}-{kind}.png"
        path.write_bytes(draw[kind]())
        made[kind] = path.name
    return made


def basin_figures(view: StudyView, out: Path, stem: str) -> list[tuple[float, str]]:
    made = []
    for value in view.values:
        path = out / f"{stem}-basin-{value:g}.png"
        path.write_bytes(render.basin_plot(str(view.path), view.spec, float(value), Output("png", DPI)))
        made.append((float(value), path.name))
    return made
