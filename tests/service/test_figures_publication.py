"""Figures for a paper (issue 29, item 4): no gap at a change of stability, readable log axes,
error bars on kappa, one legend entry per meaning, no empty plot without a curve, a narrow
cell map's title and axes whole, the continuation route's publication options and
units=physical refused where the spec has no physical section. The figures are drawn from
synthetic data; their artists are read after a draw (the figure kept instead of saved)."""

from __future__ import annotations

import inspect
from types import SimpleNamespace

import numpy as np
import pytest
from fastapi import HTTPException
from matplotlib.container import ErrorbarContainer

import figures
from figures import Output


@pytest.fixture
def drawn(monkeypatch):
    """drawn(module): the figures its next call makes, drawn and kept open (not saved)."""
    kept: list = []

    def keep(fig, out="png", dpi=150):
        fig.canvas.draw()
        kept.append(fig)
        return b""

    def patch(module):
        monkeypatch.setattr(module, "_save", keep)
        return kept
    yield patch
    for fig in kept:
        figures.plt.close(fig)


def continuation(curves: int = 1) -> dict:
    lam = np.linspace(1.0, 2.0, 41)
    cyc = np.stack([np.sin(lam), np.full(41, np.nan)], axis=1)
    return {"point_branch": np.zeros(41, int), "value": lam, "stable": lam < 1.5, "cycle_x_s1": cyc,
            "spectral_radius": np.exp(2.5 * (lam - 1.5)), "branch_period": np.array([1]),
            "bifurcation_type": np.array(["period-doubling"]), "bifurcation_value": np.array([1.5]),
            "bifurcation_state": np.array([[np.sin(1.5), 0.0]]),
            "curve_type": np.array(["fold"] * curves), "curve_point_curve": np.repeat(np.arange(curves), 5),
            "curve_value": np.tile(np.linspace(1, 2, 5), curves),
            "curve_value2": np.repeat(np.linspace(0.1, 0.4, curves), 5), "curve_parameters": ["zeta"] * curves}


def labels_do_not_overlap(axis) -> list:
    shown = [t for t in axis.get_ticklabels(which="both") if t.get_visible() and t.get_text()]
    lo, hi = sorted(axis.get_view_interval())
    shown = [t for t, v in zip(shown, [t.get_position()[1 if axis.axis_name == "y" else 0] for t in shown])
             if lo <= v <= hi]
    boxes = [t.get_window_extent() for t in shown]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b), [t.get_text() for t in shown]
    return [t.get_text() for t in shown]


def test_the_stable_and_unstable_runs_share_their_end_point(drawn):
    assert figures.continuation.stability_runs(np.array([True, True, False, False, True])) == \
        [(True, 0, 2), (False, 2, 4), (True, 4, 4)]
    kept = drawn(figures.continuation)
    figures.continued_branches(np.linspace(1, 2, 9), np.zeros(9), continuation(), "omega", "h")
    top = kept[0].axes[0]
    lines = [ln for ln in top.get_lines() if ln.get_gid() == "continued-branch"]
    assert [ln.get_linestyle() for ln in lines] == ["-", "--"]
    (xs, ys), (xu, yu) = (ln.get_data() for ln in lines)
    assert (xs[-1], ys[-1]) == (xu[0], yu[0])  # no gap at the change of stability


@pytest.mark.parametrize("rho", [(0.3, 3.2), (0.9, 1.3), (1e-3, 40.0)])
def test_the_multiplier_log_axis_has_readable_labels(drawn, rho):
    kept = drawn(figures.continuation)
    oc = continuation()
    oc["spectral_radius"] = np.geomspace(*rho, 41)
    figures.continued_branches(np.linspace(1, 2, 9), np.zeros(9), oc, "omega", "h")
    texts = labels_do_not_overlap(kept[0].axes[1].yaxis)
    assert len(texts) >= 2 and not any("times" in t or "^" in t for t in texts)


def test_the_escape_rates_have_error_bars_and_the_fits_one_legend_entry(drawn):
    kept = drawn(figures.transients)
    t = np.arange(0, 2000, 4.0)
    kappa = np.geomspace(3e-3, 4e-2, 8)
    curves = np.array([np.where(t < 256, 1.0, np.exp(-k * (t - 256))) for k in kappa])
    figures.survival(t, curves, np.linspace(1, 2, 8), kappa, 256.0, "omega", "h", kappa_err=0.1 * kappa)
    left, right = kept[0].axes
    bars = [c for c in right.containers if isinstance(c, ErrorbarContainer)]
    assert bars and bars[0].has_yerr
    labels = [t.get_text() for t in left.get_legend().get_texts()]
    assert sum(label.startswith("fit") for label in labels) == 1
    assert len(set(labels)) == len(labels)
    for axis in (left.yaxis, right.yaxis):
        assert len(labels_do_not_overlap(axis)) >= 2


def test_the_curves_view_one_entry_per_kind_and_no_empty_plot(drawn):
    kept = drawn(figures.continuation)
    figures.continued_curves(continuation(curves=4), "omega", "h")
    assert [t.get_text() for t in kept[0].axes[0].get_legend().get_texts()] == ["fold (zeta)"]
    figures.continued_curves(continuation(curves=0), "omega", "h")
    ax = kept[1].axes[0]
    assert ax.get_legend() is None and not list(ax.get_yticks())
    assert any("no two-parameter curve" in t.get_text() for t in ax.texts)


def test_the_continuation_figures_take_the_publication_size(drawn):
    kept = drawn(figures.continuation)
    figures.continued_branches(np.linspace(1, 2, 9), np.zeros(9), continuation(), "omega", "h",
                               Output(width=85 / 25.4, title=False))
    assert kept[0].get_figwidth() == pytest.approx(85 / 25.4)
    assert not kept[0].axes[0].get_title()
    from service.routes import maps
    assert "pub" in inspect.signature(maps.orbit_continuation).parameters


def test_a_narrow_cell_map_keeps_its_title_and_its_axes(drawn):
    kept = drawn(figures.basins)  # basin_difference ends in basins._finish_cell_map
    x, y = np.linspace(-1, 1, 30), np.linspace(-1, 1, 24)
    change = np.where(x[:, None] > 0, 1, 0) * np.ones((1, 24), int)
    resp = np.where(change == 1, "P1", "P2")
    figures.basin_difference(change, resp, np.where(change == 1, "chaotic", "P2"), x, y, ("study-a", "study-b"),
                             "x0", "y0", "where the response differs: study-b against study-a at omega = 1.5",
                             Output(width=85 / 25.4))
    fig = kept[0]
    ax = fig.axes[0]
    inside = fig.bbox
    title = ax.title.get_window_extent()
    assert inside.x0 <= title.x0 and title.x1 <= inside.x1  # not cut at the figure's edges
    box = ax.get_window_extent()
    assert box.height > 0.5 * box.width  # not squeezed into a strip by the legend below


def test_units_physical_without_a_physical_section_is_a_422_at_units():
    from service.routes.queries import publication

    specs = {"a": {"name": "no scales"}, "b": {"physical": {"D0_um": 10.0}}}
    registry = SimpleNamespace(get=lambda sid: SimpleNamespace(spec=specs[sid]) if sid in specs else None)

    def ask(units, path=None, query=None):
        request = SimpleNamespace(path_params=path or {}, query_params=query or {})
        return publication(request, registry, units=units, width=None, height=None, font_size=None, title=True,
                           panel=None)

    with pytest.raises(HTTPException) as err:
        ask("physical", {"study_id": "a"})
    assert err.value.status_code == 422 and err.value.detail[0]["loc"] == ["query", "units"]
    with pytest.raises(HTTPException):
        ask("physical", query={"studies": "b,a"})  # /compare: any of its studies
    assert ask("physical", {"study_id": "b"})["physical"] is True
    assert ask(None, {"study_id": "a"})["physical"] is True  # the default: physical where it can be
    assert ask("dimensionless", {"study_id": "a"})["physical"] is False


def test_a_transient_chaotic_set_is_named_and_coloured_as_the_catalogue_says(drawn):
    kept = drawn(figures.bifurcations)
    s = np.linspace(1, 2, 5)
    att = [{"scan": v, "branch": 0, "motion": 1, "period": 1, "points": np.array([0.5])} for v in s] + \
          [{"scan": v, "branch": figures.TRANSIENT_LABEL, "motion": 3, "period": 0,
            "points": np.linspace(-0.2, 0.2, 9)} for v in s]
    figures.bifurcation(s, att, "omega", "x_s1", "h")
    legend = kept[0].axes[0].get_legend()
    entries = {t.get_text(): h.get_facecolor() for t, h in zip(legend.get_texts(), legend.legend_handles)
               if hasattr(h, "get_facecolor")}  # the colour patches (the marker keys are lines)
    name, color = figures.RESERVED[figures.TRANSIENT_LABEL]
    assert name.startswith("transient chaotic set") and name in entries and "unlabelled" not in entries
    assert figures.to_rgb(color) == pytest.approx(entries[name][:3])
    assert color != figures.branch_color(0)  # not the P1 branch's colour
    assert figures.transient_legend([]).startswith("transient chaotic set")
    assert figures.transient_legend([{"attractor": -1, "escapes": 26, "exits": [
        {"name": "P1", "share": 1.0, "low": 0.87, "high": 1.0}]}]).startswith("transient chaotic set, fate of 26")


def test_the_escape_rate_figure_in_a_journal_column_stacks_its_panels(drawn):
    kept = drawn(figures.transients)
    t = np.arange(0, 1000, 4.0)
    kappa = np.geomspace(3e-3, 4e-2, 4)
    figures.survival(t, np.exp(-np.outer(kappa, t)), np.linspace(1, 2, 4), kappa, 0.0, "omega", "h",
                     Output(width=85 / 25.4), kappa_err=0.1 * kappa)
    top, bottom = (ax.get_window_extent() for ax in kept[0].axes)
    assert bottom.y1 < top.y0 and top.width > 0.6 * kept[0].bbox.width


def test_compared_classes_in_their_reserved_colours_and_the_catalogue_words(drawn):
    def apart(a: str, b: str) -> float:
        return float(np.abs(np.subtract(figures.to_rgb(a), figures.to_rgb(b))).sum())

    chaotic = figures.response_color("chaotic")
    assert apart(figures.response_color("P1"), chaotic) > 0.5  # P1 was #CC6677 beside chaotic's #EE6677
    assert figures.response_color("P1") == figures.response_class_color(1)  # as /map colours it
    assert figures.response_color("transient chaotic set") == figures.RESERVED[figures.TRANSIENT_LABEL][1]
    assert figures.response_color("undetermined") == figures.RESERVED[-3][1]
    kept = drawn(figures.compare)
    s = np.linspace(1, 2, 5)
    figures.compared_fractions(s, np.full((2, 3, 5), 0.3), ["a", "b"], ["P1", "chaotic", "transient chaotic set"],
                               "omega", "h")
    texts = [t.get_text() for t in kept[0].axes[0].get_legend().get_texts()]
    assert texts == ["P1", "chaotic", "transient chaotic set", "a", "b"]
