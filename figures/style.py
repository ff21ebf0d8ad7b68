"""What every figure shares: the colours, the reserved labels' colours and the legends'
words, `Output` (format, resolution, publication size), `Axis`, the figure and its saving.
The matplotlib backend (Agg) is set here, once, before pyplot is imported.

Colours are keyed by attractor *branch* (an attractor followed along the scan), never by
the order labels appear in one slice, so one colour is one response across the whole scan.
The branch palette is Paul Tol's "muted" qualitative scheme (colour-blind safe); unbounded,
undetermined (not converged), not computed and the transient chaotic set have reserved
colours outside it. Every name of a class or a reserved label is pgtcore.vocabulary's.
"""

from __future__ import annotations

import io
import textwrap
from dataclasses import dataclass

import matplotlib
import matplotlib.text

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter  # noqa: E402

from pgtcore.errors import FieldError  # noqa: E402
from pgtcore.vocabulary import (LABEL_NAMES, MOTION_NAMES, NOT_COMPUTED_LABEL, TRANSIENT_LABEL,  # noqa: E402
                                UNBOUNDED_LABEL, UNDETERMINED_LABEL, Motion, attractor_name)

PALETTE = ("#CC6677", "#332288", "#DDCC77", "#117733", "#88CCEE", "#882255", "#44AA99", "#999933", "#AA4499")
RESERVED = {label: (LABEL_NAMES[label], color) for label, color in
            ((NOT_COMPUTED_LABEL, "#EEEEEE"), (UNBOUNDED_LABEL, "#000000"), (UNDETERMINED_LABEL, "#8C8C8C"),
             (TRANSIENT_LABEL, "#C2A5CF"))}
UNLABELLED = "#BBBBBB"  # computed, not yet matched to a branch (a running study)
MOTION = {int(m): name for m, name in MOTION_NAMES.items()}
MOTION_COLOR = {Motion.UNDETERMINED: "#8C8C8C", Motion.PERIODIC: "#4477AA", Motion.QUASIPERIODIC: "#228833",
                Motion.CHAOTIC: "#EE6677", Motion.UNBOUNDED: "#000000"}
FORMATS = {"png": "image/png", "svg": "image/svg+xml", "pdf": "application/pdf"}

plt.rcParams.update({"font.size": 9, "axes.titlesize": 9.5, "axes.labelsize": 9, "legend.fontsize": 7.5,
                     "figure.constrained_layout.use": True, "svg.fonttype": "none", "pdf.fonttype": 42})
# svg.fonttype none / pdf.fonttype 42: text stays text (editable, searchable) in vector output


@dataclass(frozen=True)
class Output:
    """How a figure is written: format, PNG resolution, and for publication its size in
    inches (None: the figure's own), font size in points (None: 9), title on or off, and
    one panel of a multi-panel figure by name (None: all). With a size given, the figure is
    exactly that size (no tight bounding box, which would change it)."""

    fmt: str = "png"
    dpi: int = 150
    width: float | None = None
    height: float | None = None
    font_size: float | None = None
    title: bool = True
    panel: str | None = None
    physical: bool = True  # physical units where the spec gives the scales (False: dimensionless)


@dataclass(frozen=True)
class Axis:
    """An axis of a figure: its label (symbol and unit) and the factor from the stored
    (dimensionless) values to the values drawn (1: dimensionless; D0 in um for um, ...)."""

    label: str
    factor: float = 1.0

    def __call__(self, values):
        return np.asarray(values, dtype=float) * self.factor


def _axis(a: "Axis | str") -> Axis:
    return a if isinstance(a, Axis) else Axis(a)


def _fonts(out: Output) -> dict:
    if out.font_size is None:
        return {}
    f = float(out.font_size)
    return {"font.size": f, "axes.titlesize": f + 0.5, "axes.labelsize": f, "legend.fontsize": max(f - 1.5, 4),
            "xtick.labelsize": max(f - 1, 4), "ytick.labelsize": max(f - 1, 4), "legend.title_fontsize": f}


def figure(out: Output, size: tuple[float, float], *args, **kw):
    """plt.subplots at the figure's own size or the one asked for, fonts as asked for."""
    w, h = size
    if out.width is not None and out.height is None:
        h *= out.width / w
    if out.height is not None and out.width is None:
        w *= out.height / h
    with plt.rc_context(_fonts(out)):
        fig, axes = plt.subplots(*args, figsize=(out.width or w, out.height or h), **kw)
    fig._pgt_fonts = _fonts(out)  # type: ignore[attr-defined]  # applied again to text added later
    return fig, axes


def set_heading(target, text: str, out: Output, suptitle: bool = False) -> None:
    if not out.title or not text:
        return
    size = (out.font_size or 9) + 0.5
    fig = target if suptitle else target.figure
    # wrapped to the figure's width: at 85 mm a one-line title ran past both edges and was cut
    # (an average glyph is ~0.6 em wide; a title over the axes has ~85 % of the width)
    chars = max(int(0.85 * fig.get_figwidth() * 72 / (0.6 * size)), 20)
    text = "\n".join(textwrap.fill(line, chars) for line in text.split("\n"))
    if suptitle:
        target.suptitle(text, fontsize=size)
    else:
        target.set_title(text)


def panels(names: tuple[str, ...], out: Output) -> tuple[str, ...]:
    """The panels to draw: all, or the one `out.panel` names (PanelError otherwise)."""
    if out.panel is None:
        return names
    if out.panel not in names:
        raise PanelError(out.panel, names)
    return (out.panel,)


class PanelError(FieldError):
    """A panel this figure does not have (the service answers 422 at `panel`)."""

    location = ("query",)

    def __init__(self, panel: str, names: tuple[str, ...]) -> None:
        super().__init__("panel", f"{panel!r} is not a panel of this figure; its panels: {', '.join(names)}")


def branch_color(branch: int) -> str:
    if branch < 0:
        return RESERVED.get(branch, ("", UNLABELLED))[1]
    return PALETTE[branch % len(PALETTE)]


def response_name(a: dict) -> str:
    return attractor_name(a.get("motion", -1), a.get("period", 0))


def share(fraction: float) -> str:
    """A basin share as a reader should see it: never "0 %" for an attractor that has cells."""
    if fraction is None or not np.isfinite(fraction):
        return "?"
    pct = 100 * fraction
    if pct == 0:
        return "0 %"
    if pct < 0.1:
        return "< 0.1 %"
    if pct < 10:
        return f"{pct:.1f} %"
    return f"{pct:.0f} %"


def _ticks(ax) -> None:
    # at most ~6 labels an axis (4 on a narrow one), so that they never collide; a log axis
    # keeps a log locator (MaxNLocator on one gave linear ticks whose labels overlapped)
    narrow = ax.figure.get_figwidth() < 5
    for a, most in ((ax.xaxis, 4 if narrow else 6), (ax.yaxis, 6)):
        if a.get_scale() == "log":
            log_ticks(a)
        else:
            a.set_major_locator(MaxNLocator(most))


def _plain(v: float, _pos: object = None) -> str:
    return f"{v:g}"


def log_ticks(axis) -> None:
    """A log axis readable at any span: labels at 1, 2, 5 x 10^k where the axis spans under
    two decades (else at the decades only, thinned to at most 6), written as plain numbers
    (0.02, not 2 x 10^-2), and no labels on the minor ticks (matplotlib's minor labels on a
    short log axis were what overlapped or vanished)."""
    lo, hi = sorted(axis.get_view_interval())
    decades = np.log10(hi / lo) if lo > 0 and hi > 0 else 10.0
    subs: tuple[float, ...] = (1.0, 2.0, 5.0) if decades < 2 else (1.0,)
    if decades < 0.6:  # under a factor 4: 1, 2, 5 would leave one label or none
        subs = tuple(float(k) for k in range(1, 10))
    axis.set_major_locator(LogLocator(base=10, subs=subs, numticks=7))
    axis.set_major_formatter(FuncFormatter(_plain))
    axis.set_minor_locator(LogLocator(base=10, subs=tuple(range(2, 10)), numticks=12))
    axis.set_minor_formatter(NullFormatter())


def place_legend(ax, out: Output, **kw) -> None:
    """The legend right of the axes, or below them on a narrow (journal-column) figure,
    where beside them it would leave the data no room."""
    fig = ax.figure
    if fig.get_figwidth() < 5:
        legend = ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=1, frameon=False, **kw)
        if out.height is None:  # the height the legend below takes, added: else it squeezed the axes to a strip
            rows = len(legend.get_texts()) + (1 if kw.get("title") else 0)
            pt = (out.font_size - 1.5 if out.font_size else plt.rcParams["legend.fontsize"])
            fig.set_size_inches(fig.get_figwidth(), fig.get_figheight() + rows * 1.35 * max(pt, 4) / 72 + 0.3)
    else:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), frameon=False, **kw)


def margins(ax, values, axis: str = "x") -> None:
    """Limits that keep the first and last values off the spines: half a step (or 3 % of
    the range) beyond each end."""
    v = np.unique(np.asarray(values, dtype=float)[np.isfinite(values)])
    if not len(v):
        return
    span = float(v[-1] - v[0])
    pad = max(0.5 * float(np.min(np.diff(v))) if len(v) > 1 else 0.0, 0.03 * span) if span > 0 else \
        0.05 * max(abs(float(v[0])), 1.0)
    (ax.set_xlim if axis == "x" else ax.set_ylim)(v[0] - pad, v[-1] + pad)


def _save(fig, out: "Output | str" = "png", dpi: int = 150) -> bytes:
    out = out if isinstance(out, Output) else Output(out, dpi)
    fonts = getattr(fig, "_pgt_fonts", {})
    if fonts:  # legends and labels made after plt.subplots: the size asked for
        size = fonts["font.size"]
        for text in fig.findobj(matplotlib.text.Text):
            if text.get_text():
                text.set_fontsize(size if text.get_fontsize() >= size - 2 else max(size - 1.5, 4))
    buf = io.BytesIO()
    exact = out.width is not None or out.height is not None
    fig.savefig(buf, format=out.fmt, dpi=out.dpi, bbox_inches=None if exact else "tight",
                metadata=None if out.fmt != "png" else {"Software": None})
    plt.close(fig)
    return buf.getvalue()


def title(what: str, scan_name: str, value: float | None = None, others: dict | None = None) -> str:
    head = f"{what} at {scan_name} = {value:g}" if value is not None else what
    if others:
        head += "\n" + ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in others.items())
    return head


def marker_keys() -> list:
    """The marker half of the one legend: what a large and a small point mean."""
    return [Line2D([], [], ls="", marker="o", ms=6, mfc="white", mec="black", mew=1.2,
                   label="periodic orbit (its Poincare points)"),
            Line2D([], [], ls="", marker=".", ms=5, color="0.3", label="chaotic / quasi-periodic set")]


def hex_rgb(color: str) -> tuple[float, float, float]:
    return to_rgb(color)
