"""Curves of every branch along the scan: basin fractions (with their standard errors, or
stacked) and the DSR, DIR and BDIR rates."""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .style import (RESERVED, Axis, Output, _axis, _save, _ticks, branch_color, figure, margins, panels,
                    place_legend, set_heading)


def fractions(scan: np.ndarray, table: dict[int, np.ndarray], reserved: dict[int, np.ndarray],
              scan_axis: "Axis | str", heading: str, out: Output = Output(), errors: dict[int, np.ndarray] | None = None,
              reserved_errors: dict[int, np.ndarray] | None = None,
              names: dict[int, str] | None = None) -> bytes:
    """Basin fractions along the scan. With standard errors (the default of the service): one
    curve a branch and reserved state with a +-1 s.e. band and +-2 s.e. error bars (the
    fractions are estimates from N initial values); without: stacked bands."""
    sa = _axis(scan_axis)
    order = np.argsort(scan)
    fig, ax = figure(out, (7, 3.6))
    labels = [f"branch {b}" + (f": {names[b]}" if names and b in names else "") for b in table] + \
        [RESERVED[r][0] for r in reserved]
    stack = [table[b][order] for b in table] + [reserved[r][order] for r in reserved]
    colors = [branch_color(b) for b in table] + [RESERVED[r][1] for r in reserved]
    x = sa(scan[order])
    if errors is not None:
        errs = [errors.get(b, np.zeros_like(table[b]))[order] for b in table]
        errs += [(reserved_errors or {}).get(r, np.zeros_like(reserved[r]))[order] for r in reserved]
        for f, e, c, name in zip(stack, errs, colors, labels):
            e = np.nan_to_num(e)
            ax.fill_between(x, np.clip(f - e, 0, 1), np.clip(f + e, 0, 1), color=c, alpha=0.25, lw=0, step=None)
            ax.errorbar(x, f, yerr=2 * e, fmt="o-", ms=3, lw=1.1, capsize=2.5, elinewidth=0.8, color=c, label=name,
                        mec="black" if c == "#000000" else c)
        ax.set_ylim(-0.03, 1.03)
    elif stack:
        ax.stackplot(x, *stack, colors=colors, labels=labels, edgecolor="white", linewidth=0.3, step=None)
        ax.set_ylim(0, 1)
    margins(ax, x)
    ax.set_xlabel(sa.label)
    ax.set_ylabel("basin fraction" + (" (band: +-1 s.e., bars: +-2 s.e.)" if errors is not None else ""))
    set_heading(ax, heading, out)
    handles = [Patch(facecolor=c, edgecolor="0.4", label=n) for c, n in zip(colors, labels)][:20]
    place_legend(ax, out, handles=handles, title="colour: branch")
    _ticks(ax)
    return _save(fig, out)


RATE_PANELS = ("dsr", "dir", "bdir")


def rates(scan: np.ndarray, curves: dict[str, dict[int, np.ndarray]], means: dict[str, np.ndarray],
          scan_axis: "Axis | str", heading: str, out: Output = Output()) -> bytes:
    """DSR, DIR and BDIR of every branch along the scan, with the mean over initial values
    (`out.panel`: one of dsr, dir, bdir)."""
    sa = _axis(scan_axis)
    names = panels(RATE_PANELS, out)
    fig, axes = figure(out, (7, 2.1 * len(names) + 0.1), len(names), 1, sharex=True, squeeze=False)
    axes = axes[:, 0]
    order = np.argsort(scan)
    x = sa(scan[order])
    for ax, name in zip(axes, names):
        for b, c in curves.get(name, {}).items():
            ax.plot(x, c[order], "o-", ms=2.5, lw=0.8, color=branch_color(b))
        ax.plot(x, means[name][order], "-", color="black", lw=1.2)
        ax.set_ylabel(name.upper())
        ax.set_ylim(-0.03, 1.03)
        _ticks(ax)
    margins(axes[-1], x)
    bs = list(curves.get("dsr", {}))
    handles = [Line2D([], [], color="black", label="mean over initial values")]
    handles += [Line2D([], [], marker="o", color=branch_color(b), label=f"branch {b}") for b in bs[:24]]
    place_legend(axes[-1] if fig.get_figwidth() < 5 else axes[0], out, handles=handles,
                 title=f"colour: branch ({len(bs)}" + (", 24 shown)" if len(bs) > 24 else ")"))
    axes[-1].set_xlabel(sa.label)
    set_heading(axes[0], heading, out)
    return _save(fig, out)
