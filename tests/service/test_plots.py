"""The figures themselves (figures/), drawn from synthetic catalogues whose truth is
known: what a reader must see is checked in the pixels, sizes in the files."""

from __future__ import annotations

import io
import re

import matplotlib.image
import numpy as np
import pytest

import figures
from worker.study import FieldError

P1, CHAOS = 1, 0  # branches: their colours are PALETTE[1] and PALETTE[0]


def coexisting(n_scan: int = 9, points: int = 64, p1_at: float = 0.3) -> tuple[np.ndarray, list[dict]]:
    """At every scan value a chaotic set holding 99 % of the initial values (a cloud of 64
    points over [-1, 1]) and a period-1 orbit holding 1 %, its point inside the cloud's range."""
    rng = np.random.default_rng(1)
    scan = np.linspace(4.0, 4.4, n_scan)
    rows = []
    for s in scan:
        rows.append({"scan": s, "label": 0, "branch": CHAOS, "motion": int(figures.Motion.CHAOTIC), "period": 0,
                     "fraction": 0.99, "points": rng.uniform(-1, 1, points)})
        one = np.full(points, np.nan)
        one[0] = p1_at
        rows.append({"scan": s, "label": 1, "branch": P1, "motion": int(figures.Motion.PERIODIC), "period": 1,
                     "fraction": 0.01, "points": one})
    return scan, rows


def pixels_of(png: bytes, color: str, tol: float = 0.06) -> int:
    image = matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]
    return int((np.abs(image - np.array(figures.hex_rgb(color))).max(axis=-1) < tol).sum())


def test_a_one_percent_orbit_is_visible_beside_a_99_percent_chaotic_set():
    scan, rows = coexisting()
    png = figures.bifurcation(scan, rows, "omega", "x_s1 / D0", "test", figures.Output("png", 100))
    orbit = pixels_of(png, figures.branch_color(P1))
    cloud = pixels_of(png, figures.branch_color(CHAOS))
    # every one of the 9 orbit points is a marker of ~4.5 pt (~6 px at 100 dpi): ~25 px each
    # of its colour even where it sits in the cloud; without them (the per-cell figure) none
    assert orbit > 9 * 12, orbit
    assert cloud > 9 * 20, cloud
    without = figures.bifurcation(scan, [r for r in rows if r["branch"] == CHAOS], "omega", "x_s1", "test",
                                  figures.Output("png", 100))
    assert pixels_of(without, figures.branch_color(P1)) < 20  # the check sees the orbit, nothing else


def test_the_end_values_are_off_the_spines():
    scan, rows = coexisting(n_scan=5)
    fig_bytes = figures.bifurcation(scan, rows, "omega", "x", "t", figures.Output("svg"))
    # the axis runs from half a step before the first value to half a step after the last
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    figures.margins(ax, scan)
    lo, hi = ax.get_xlim()
    plt.close(fig)
    assert lo == pytest.approx(4.0 - 0.05) and hi == pytest.approx(4.4 + 0.05)
    assert b"<svg" in fig_bytes


def test_publication_size_fonts_and_text_as_text():
    scan, rows = coexisting()
    out = figures.Output("svg", 150, width=85 / 25.4, height=60 / 25.4, font_size=7, title=False)
    svg = figures.bifurcation(scan, rows, "omega", "x_s1 / D0", "a title nobody wants", out).decode()
    width = float(re.search(r'<svg[^>]*width="([0-9.]+)pt"', svg).group(1))
    height = float(re.search(r'<svg[^>]*height="([0-9.]+)pt"', svg).group(1))
    assert width == pytest.approx(85 / 25.4 * 72, abs=0.5) and height == pytest.approx(60 / 25.4 * 72, abs=0.5)
    assert "<text" in svg and "x_s1 / D0" in svg  # text stays text, not glyph paths
    assert "a title nobody wants" not in svg
    assert "font-size: 7px" in svg or "font: 7px" in svg or "7px" in svg


def test_a_basin_map_in_vector_output_is_one_image():
    nx = ny = 60
    labels = (np.add.outer(np.arange(nx), np.arange(ny)) % 3).astype(int)
    catalogue = [{"label": k, "branch": k, "motion": 1, "period": k + 1, "fraction": 1 / 3} for k in range(3)]
    x = y = np.linspace(-3, 3, nx)
    svg = figures.basin(labels, x, y, catalogue, {}, "x_s1 / D0", "v_s1", "basin", figures.Output("svg"))
    pdf = figures.basin(labels, x, y, catalogue, {}, "x_s1 / D0", "v_s1", "basin", figures.Output("pdf"))
    assert svg.count(b"<image") == 1 and len(svg) < 80_000  # 3600 cells would be 3600 paths otherwise
    assert len(pdf) < 60_000


def test_small_basins_are_never_zero_percent():
    assert figures.share(0.004) == "0.4 %" and figures.share(0.0004) == "< 0.1 %" and figures.share(0.5) == "50 %"
    a = {"label": 2, "branch": 3, "motion": 1, "period": 1, "fraction": 0.004}
    assert figures.legend_name(2, a) == "branch 3: P1 (0.4 %)"


def test_one_panel_and_an_unknown_panel():
    scan = np.linspace(1, 2, 5)
    curves = {n: {0: np.linspace(0, 1, 5)} for n in figures.RATE_PANELS}
    means = {n: np.linspace(0, 1, 5) for n in figures.RATE_PANELS}
    one = figures.rates(scan, curves, means, "omega", "r", figures.Output("svg", panel="dir")).decode()
    assert "DIR" in one and "BDIR" not in one and "DSR" not in one
    with pytest.raises(FieldError, match="'phase' is not a panel of this figure; its panels: dsr, dir, bdir"):
        figures.rates(scan, curves, means, "omega", "r", figures.Output("png", panel="phase"))


def test_compared_diagrams_show_both_studies_where_their_orbits_coincide():
    scan = np.linspace(4.0, 4.4, 9)
    same = {"scan": scan, "value": np.full(9, 0.3), "periodic": np.ones(9, bool)}
    png = figures.compared_bifurcation({"A": same, "B": dict(same)}, scan, "omega", "x_s1 / D0", "t",
                                       figures.Output("png", 100))
    # B's marker (5 pt) is drawn on top of A's (8 pt): a ring of A's colour ~1.5 pt wide
    # (~2 px at 100 dpi, ~60 px nominal less the black edges and antialiasing) stays around each of B's
    a, b = pixels_of(png, figures.PALETTE[0]), pixels_of(png, figures.PALETTE[1])
    legend_a = pixels_of(figures.compared_bifurcation({"A": {k: v[:0] for k, v in same.items()}, "B": same}, scan,
                                                      "omega", "x", "t", figures.Output("png", 100)), figures.PALETTE[0])
    assert a - legend_a > 9 * 10 and b > 9 * 12, (a, legend_a, b)


def test_the_basin_difference_marks_exactly_the_changed_cells():
    n = 20
    change = np.zeros((n, n), dtype=np.int8)
    change[2:5, 3:7] = 1  # 12 cells
    ra = np.full((n, n), "P1", dtype=object)
    rb = ra.copy()
    rb[change == 1] = "chaotic"
    x = y = np.linspace(-3, 3, n)
    out = figures.Output("png", 100, width=5, height=4, title=False)
    png = figures.basin_difference(change, ra, rb, x, y, ("A", "B"), "x", "v", "", out)
    one = figures.basin_difference(np.where(np.arange(n * n).reshape(n, n) == 0, 1, 0).astype(np.int8), ra, rb, x, y,
                                   ("A", "B"), "x", "v", "", out)
    red, single = pixels_of(png, figures.CHANGE_COLORS[1]), pixels_of(one, figures.CHANGE_COLORS[1])
    # 12 changed cells against 1 (the legend's swatch in both): the map's red area is 12 times one cell's
    assert (red - single) / max(single - pixels_of(figures.basin_difference(np.zeros((n, n), np.int8), ra, ra, x, y,
                                                                            ("A", "B"), "x", "v", "", out),
                                                   figures.CHANGE_COLORS[1]), 1) == pytest.approx(11, rel=0.15)
    svg = figures.basin_difference(change, ra, rb, x, y, ("A", "B"), "x", "v", "", figures.Output("svg")).decode()
    assert "P1 -&gt; chaotic: 12 cells" in svg or "P1 -> chaotic: 12 cells" in svg
