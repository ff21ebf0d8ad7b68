"""A two-parameter study (spec scan2) addressed by its two values everywhere, over real HTTP
(uvicorn, its LocalCluster, SQLite, Zarr): the status and the client list both axes; the
basin and the trajectory of a map point by (value, value2) in JSON, NetCDF and PNG, the
wrong ones a 422 at the field; the views along the scan read the slice of a fixed value2
on the real first axis; `pgt fetch --value2` reads them too (without it the route's 422 in
one line); /compare reads a map by its slice of one value2; the exports carry the values,
not the flattened index; no figure of the map has an axis in the store's flattened scan
index; and the page's map view in headless Chromium: the map, a click to a point's basin,
a click to a cell's trajectory as large as the one-axis view's (screenshot in the service's
data folder)."""

from __future__ import annotations

import copy
import json
import shutil
import time

import httpx
import matplotlib.figure
import numpy as np
import pytest
import xarray as xr

from api.client import Client, ServiceError
from helpers import SMALL_SPEC
from procs import Service, wait_for
from service import render
import figures
from worker import queries

from test_map_http import SPEC

PNG = b"\x89PNG\r\n\x1a\n"
EPS, OMEGA = SPEC["scan"]["values"], SPEC["scan2"]["values"]

pytestmark = pytest.mark.slow  # a service start, the map and a small one-axis study: ~1.5 min on this machine


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    svc = Service(tmp_path_factory.mktemp("mapviews")).start()
    client = Client(svc.url)
    sid = client.submit({**copy.deepcopy(SPEC), "name": "map views"}, key="map-views")
    one = client.submit(copy.deepcopy(SMALL_SPEC), key="one-axis")
    for s in (sid, one):
        assert client.wait(s, timeout=600, progress=False)["state"] == "done"
    yield svc, client, sid, one
    svc.stop()


def _field(r: httpx.Response) -> list:
    assert r.status_code == 422, (r.status_code, r.text[:300])
    return r.json()["detail"][0]["loc"]


def test_the_status_and_the_client_list_both_axes(studies):
    svc, client, sid, one = studies
    st = client.status(sid)
    assert st["scan_name"] == "eps" and st["scan2_name"] == "omega" and st["scan2_values"] == OMEGA
    assert st["axes"] == [{"name": "eps", "values": EPS}, {"name": "omega", "values": OMEGA}]
    axes = client.axes(sid)
    assert list(axes) == ["eps", "omega"] and axes["omega"].tolist() == OMEGA
    assert list(client.axes(one)) == ["omega"] and "scan2_name" not in client.status(one)


def test_basin_and_trajectory_of_a_map_point_by_its_two_values(studies):
    svc, client, sid, one = studies
    store = queries.open_study(str(svc.data / "studies" / f"{sid}.zarr"))
    url = f"{svc.url}/studies/{sid}"
    for j, omega in enumerate(OMEGA):
        for i, eps in enumerate(EPS):
            k = j * len(EPS) + i  # the store's flattened point (scan2-major)
            body = httpx.get(f"{url}/basin", params={"value": eps + 1e-4, "value2": omega}, timeout=60).json()
            assert body["scan"] == eps and body["value2"] == omega and body["scan2_name"] == "omega"
            np.testing.assert_array_equal(np.asarray(body["labels"]), store.label.values[k])
            labels = client.basin(sid, eps, omega)
            assert float(labels.eps) == eps and float(labels.omega) == omega
            np.testing.assert_array_equal(labels.values, store.label.values[k])
    png = httpx.get(f"{url}/basin", params={"value": 0.03, "value2": 2.75, "format": "png"}, timeout=120)
    assert png.status_code == 200 and png.content.startswith(PNG)
    assert "omega2.75" in png.headers["content-disposition"]
    tr = client.trajectory(sid, 0.03, 1.0, 0.0, periods=2, value2=2.75)
    k = 1 * len(EPS) + 2
    assert tr.attrs["omega"] == 2.75 and tr.attrs["scan"] == 0.03
    assert tr.attrs["label"] == int(store.label.values[k, 0, 0])  # the cell stored at (0.03, 2.75)
    np.testing.assert_allclose(tr.x_s1.values[0], store.final_state.values[k, 0, 0, 0])  # drawn from its state
    fig = httpx.get(f"{url}/trajectory", params={"value": 0.03, "value2": 2.75, "x": 1.0, "y": 0.0, "periods": 2,
                                                 "format": "png"}, timeout=120)
    assert fig.status_code == 200 and fig.content.startswith(PNG)
    # the wrong ones: a 422 at the field at fault
    assert _field(httpx.get(f"{url}/basin", params={"value": 0.03}, timeout=30)) == ["query", "value2"]
    assert _field(httpx.get(f"{url}/basin", params={"value": 0.03, "value2": 3.5}, timeout=30)) == ["query", "value2"]
    assert _field(httpx.get(f"{url}/basin", params={"value": 0.5, "value2": 2.7}, timeout=30)) == ["query", "value"]
    assert _field(httpx.get(f"{url}/basin", params={"value": 0.03, "value2": 3.5, "format": "png"},
                            timeout=30)) == ["query", "value2"]
    assert _field(httpx.get(f"{url}/trajectory", params={"value": 0.03, "x": 1, "y": 0}, timeout=30)) == \
        ["query", "value2"]
    assert _field(httpx.get(f"{url}/trajectory", params={"value": 0.03, "value2": 9, "x": 1, "y": 0, "format": "png"},
                            timeout=30)) == ["query", "value2"]
    assert _field(httpx.get(f"{svc.url}/studies/{one}/basin", params={"value": 4.4, "value2": 1.0},
                            timeout=30)) == ["query", "value2"]
    with pytest.raises(ServiceError) as err:
        client.basin(sid, 0.03, 9.0)
    assert err.value.status == 422


def test_views_along_the_scan_read_one_slice_on_the_real_axis(studies):
    svc, client, sid, one = studies
    url = f"{svc.url}/studies/{sid}"
    store = str(svc.data / "studies" / f"{sid}.zarr")
    for omega in OMEGA:
        f = client.fractions(sid, value2=omega)
        assert f.eps.values.tolist() == EPS  # the real axis, not 0..7
        want = queries.fractions(queries.map_slice(store, omega))
        for b, v in want["branches"].items():
            np.testing.assert_allclose(f.fraction.sel(branch=str(b)).values, v)
        nodes = httpx.get(f"{url}/branches", params={"value2": omega}, timeout=60).json()["nodes"]
        assert {n["scan"] for n in nodes} <= set(EPS)
        assert client.dsr(sid, value2=omega).eps.values.tolist() == EPS
    for path in ("fractions", "dsr", "branches", "sections", "bifurcation", "escape-rates"):
        assert _field(httpx.get(f"{url}/{path}", timeout=30)) == ["query", "value2"], path
        r = httpx.get(f"{url}/{path}", params={"value2": 2.75, "format": "png"}, timeout=120)
        assert r.status_code == 200 and r.content.startswith(PNG), (path, r.text[:200])
        assert _field(httpx.get(f"{svc.url}/studies/{one}/{path}", params={"value2": 1}, timeout=30)) == \
            ["query", "value2"]
    # events: every slice's with both values, or one slice's
    every = client.events(sid)
    assert set(every.scan) <= set(EPS) and set(every.scan2) <= set(OMEGA) and len(every)
    at = client.events(sid, value2=2.75)
    assert len(at) == (every.scan2 == 2.75).sum() and "scan2" not in at
    csv = client.export(sid, format="csv", table="events")
    assert set(csv.scan) <= set(EPS) and set(csv.scan2) <= set(OMEGA)
    cat = client.export(sid, format="csv")
    assert set(cat.eps) <= set(EPS) and set(cat.omega) <= set(OMEGA)


# the slice omega = 2.75 of the map as a study of its own: one scan axis (eps), the map's grid
LINE = {**{k: copy.deepcopy(v) for k, v in SPEC.items() if k not in ("scan2", "orbit_continuation")},
        "name": "eps line", "params": {"omega": 2.75}}


def _pgt(capsys, *argv: str) -> tuple[int, str]:
    """`pgt` as a user runs it against the service (its exit code, its stderr)."""
    from service.cli import main

    rc = main(list(argv))
    return rc, capsys.readouterr().err


def test_pgt_fetch_addresses_a_map_by_value2(studies, tmp_path, capsys):
    svc, client, sid, one = studies
    at = ("--url", svc.url)
    rc, err = _pgt(capsys, "fetch", sid, *at, "--what", "basin", "--value", "0.03", "--value2", "2.75",
                   "--out", str(tmp_path / "basin.nc"))
    assert rc == 0, err
    labels = xr.open_dataset(tmp_path / "basin.nc", engine="h5netcdf")
    assert float(labels.eps) == 0.03 and float(labels.omega) == 2.75
    np.testing.assert_array_equal(labels.label.values, client.basin(sid, 0.03, 2.75).values)
    for what in ("fractions", "branches"):
        rc, err = _pgt(capsys, "fetch", sid, *at, "--what", what, "--value2", "2.7", "--out", str(tmp_path / f"{what}.png"))
        assert rc == 0 and (tmp_path / f"{what}.png").read_bytes().startswith(PNG), err
    rc, err = _pgt(capsys, "fetch", sid, *at, "--what", "basin-stability", "--value2", "2.75",
                   "--out", str(tmp_path / "stability.csv"))
    assert rc == 0, err
    import pandas as pd

    stability = pd.read_csv(tmp_path / "stability.csv")
    assert len(stability) and set(stability.scan) <= set(EPS)
    pd.testing.assert_frame_equal(stability, client.basin_stability(sid, value2=2.75), check_dtype=False)
    rc, err = _pgt(capsys, "fetch", sid, *at, "--what", "events", "--value2", "2.75", "--out", str(tmp_path / "ev.csv"))
    assert rc == 0, err
    assert len(pd.read_csv(tmp_path / "ev.csv")) == len(client.events(sid, basin_changes=True, value2=2.75))
    rc, err = _pgt(capsys, "fetch", sid, *at, "--what", "trajectory", "--value", "0.03", "--value2", "2.75", "--x", "1",
                   "--y", "0", "--periods", "2", "--out", str(tmp_path / "cell.nc"))
    assert rc == 0, err
    assert xr.open_dataset(tmp_path / "cell.nc", engine="h5netcdf").attrs["omega"] == 2.75
    # a map without it, a one-axis study with it: the route's 422 at value2, in one line
    for argv in (("--what", "fractions"), ("--what", "basin", "--value", "0.03"),
                 ("--what", "escape-rates", "--out", str(tmp_path / "r.csv"))):
        rc, err = _pgt(capsys, "fetch", sid, *at, *argv)
        assert rc == 2 and "HTTP 422" in err and "value2" in err and "Traceback" not in err, (argv, err)
        assert len(err.strip().splitlines()) == 1, err
    rc, err = _pgt(capsys, "fetch", one, *at, "--what", "fractions", "--value2", "1", "--out", str(tmp_path / "f.png"))
    assert rc == 2 and "HTTP 422" in err and "value2" in err, err
    rc, err = _pgt(capsys, "fetch", sid, *at, "--what", "map", "--value2", "2.75")
    assert rc == 2 and "--value2" in err, err


def test_compare_reads_a_maps_slice_by_value2(studies):
    svc, client, sid, one = studies
    line = client.submit(copy.deepcopy(LINE), key="eps-line")
    assert client.wait(line, timeout=600, progress=False)["state"] == "done"
    store = str(svc.data / "studies" / f"{sid}.zarr")
    url = f"{svc.url}/compare"
    both = f"{sid},{line}"
    for what in ("fractions", "bifurcation"):
        loc = _field(httpx.get(url, params={"studies": both, "what": what, "format": "json"}, timeout=60))
        assert loc == ["query", "value2"], what
    r = httpx.get(url, params={"studies": both, "what": "fractions", "format": "json"}, timeout=60)
    assert sid in r.text and "omega" in r.text
    f = client.compare([sid, line], "fractions", value2=2.75)
    assert f.fraction.dims == ("study", "response", "eps") and f.eps.values.tolist() == EPS  # not 0..7
    want = queries.compare_fractions({sid: queries.map_slice(store, 2.75)})
    np.testing.assert_allclose(f.fraction.sel(study=sid, response=list(want.response.values)).values,
                               want.fraction.values[0])
    assert json.loads(f.attrs["value2_json"]) == {sid: 2.75}
    b = client.compare([sid, line], "bifurcation", value2=2.7)
    assert set(b.eps.values) <= set(EPS) and set(b.study.values) == {sid, line}
    d = client.compare([sid, line], "basin", value=0.03, value2=2.75)
    assert float(d.eps) == 0.03
    np.testing.assert_array_equal(d[f"label_{sid}"].values, client.basin(sid, 0.03, 2.75).values)
    for what, extra in (("fractions", {}), ("bifurcation", {}), ("basin", {"value": 0.03})):
        png = httpx.get(url, params={"studies": both, "what": what, "value2": 2.75, **extra}, timeout=180)
        assert png.status_code == 200 and png.content.startswith(PNG), (what, png.text[:300])
    # off the map's grid, one value too many, for studies that are no maps: 422 at value2, never a 500
    for bad in ("3.5", "2.75,2.7", "nan", "x"):
        assert _field(httpx.get(url, params={"studies": both, "what": "fractions", "value2": bad},
                                timeout=60)) == ["query", "value2"], bad
    assert _field(httpx.get(url, params={"studies": f"{line},{sid}", "what": "basin", "value": 0.03, "value2": 9,
                                         "format": "png"}, timeout=60)) == ["query", "value2"]
    assert _field(httpx.get(url, params={"studies": f"{sid},{one}", "what": "fractions", "value2": 2.75},
                            timeout=60)) == ["query", "studies"]  # eps against omega: no common axis


def test_the_exports_name_a_maps_points_by_their_values(studies, tmp_path):
    svc, client, sid, one = studies
    cat = client.export(sid, format="csv")
    assert "scan_index" not in cat.columns and {"eps", "omega"} <= set(cat.columns)
    assert "scan_index" not in client.export(one, format="csv").columns
    for table, dim in (("catalogue", "attractor"), ("events", "event")):
        path = client.download(sid, "export", tmp_path / f"{table}.nc", format="netcdf", table=table)
        ds = xr.open_dataset(path, engine="h5netcdf")
        assert f"{dim}_scan" not in ds.variables, table  # the flattened index
        assert set(ds[f"{dim}_eps"].values) <= set(EPS) and set(ds[f"{dim}_omega"].values) <= set(OMEGA), table


class Drawn:
    """Every matplotlib figure saved while drawing: its axes' labels and limits."""

    def __init__(self, monkeypatch) -> None:
        self.axes: list[dict] = []
        save = matplotlib.figure.Figure.savefig

        def recording(fig, *args, **kw):
            for ax in fig.axes:
                self.axes.append({"xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(), "xlim": ax.get_xlim(),
                                  "ylim": ax.get_ylim(), "title": ax.get_title(),
                                  "x": [np.asarray(line.get_xdata(), float) for line in ax.get_lines()
                                        if line.get_transform() is ax.transData]})  # not axhline's (0, 1)
            return save(fig, *args, **kw)

        monkeypatch.setattr(matplotlib.figure.Figure, "savefig", recording)


def test_no_figure_of_a_map_has_an_axis_in_the_flattened_index(studies, monkeypatch):
    svc, client, sid, one = studies
    store = str(svc.data / "studies" / f"{sid}.zarr")
    spec = json.loads(xr.open_zarr(store).attrs["spec_json"])  # the study's spec, as the render processes get it
    out = figures.Output("png", 60)
    along = {"fractions": render.fractions_plot, "rates": render.rates_plot, "branches": render.branches_plot,
             "sections": render.sections_plot, "survival": render.survival_plot}
    for name, fn in along.items():
        drawn = Drawn(monkeypatch)
        render.on_slice(store, spec, 2.75, fn, out)
        scan_axes = [a for a in drawn.axes if "eps" in a["xlabel"]]
        assert scan_axes, (name, [a["xlabel"] for a in drawn.axes])
        for a in scan_axes:  # eps 0.02 .. 0.035; the flattened index would be 0 .. 7
            assert 0.0 < a["xlim"][0] and a["xlim"][1] < 0.1, (name, a)
        assert all("scan_point" not in a["xlabel"] + a["ylabel"] for a in drawn.axes), name
    drawn = Drawn(monkeypatch)
    render.on_slice(store, spec, 2.7, render.bifurcation_plot, "x_s1", None, None, out)
    assert drawn.axes and all(a["xlim"][1] < 0.1 for a in drawn.axes if "eps" in a["xlabel"])
    # the continuation's branch on the real eps axis, over the grid of the slice it ran on
    drawn = Drawn(monkeypatch)
    render.continuation_plot(store, spec, "branches", out)
    assert any("eps" in a["xlabel"] for a in drawn.axes)
    assert all(0.0 < a["xlim"][0] and a["xlim"][1] < 0.1 for a in drawn.axes), drawn.axes  # panels share eps
    assert all(x.size == 0 or (x.min() > 0.0 and x.max() < 0.1) for a in drawn.axes for x in a["x"])
    # the map itself: both scan parameters on their axes
    drawn = Drawn(monkeypatch)
    render.map_plot(store, spec, "response", None, None, out)
    panel = drawn.axes[0]
    assert "eps" in panel["xlabel"] and "omega" in panel["ylabel"] and panel["ylim"][1] < 3.0, panel


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")


def test_the_page_shows_the_map_a_points_basin_and_a_cells_trajectory(studies):
    if not CHROMIUM or not DRIVER:
        pytest.skip("no chromium/chromedriver binary")
    import tempfile

    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service as DriverService
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    svc, client, sid, one = studies
    profile = tempfile.mkdtemp(prefix="pgt-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                 "--disable-dev-shm-usage", f"--user-data-dir={profile}", "--window-size=1500,1700"):
        opts.add_argument(flag)
    browser = webdriver.Chrome(service=DriverService(DRIVER), options=opts)
    try:
        browser.get(f"{svc.url}/#/studies/{sid}")
        wait_for(lambda: browser.find_element(By.ID, "map-view").is_displayed(), 30, "the map view")
        wait_for(lambda: "P1" in browser.find_element(By.ID, "map-legend").text, 30, "the map's legend")
        # the one-axis panels (the slider's basin over the flattened scan) are not shown for a map
        assert not browser.find_element(By.ID, "basin").is_displayed()
        wait_for(lambda: browser.find_element(By.ID, "map-image").get_attribute("data-loaded") == "1", 120,
                 "the map's PNG")
        canvas = browser.find_element(By.ID, "map-canvas")
        browser.execute_script("arguments[0].scrollIntoView()", canvas)
        # the cell (eps 0.03, omega 2.75): plot area 54..470 x 10..340 of 480 x 380, 4 x 2 cells
        ActionChains(browser).move_to_element_with_offset(canvas, 314 - 240, 92 - 190).click().perform()
        status = wait_for(lambda: "basin at" in (t := browser.find_element(By.ID, "map-basin-status").text) and t,
                          60, "the point's basin")
        assert "eps = 0.03" in status and "omega = 2.75" in status, status
        basin = browser.find_element(By.ID, "map-basin")
        ActionChains(browser).move_to_element_with_offset(basin, 321 - 210, 165 - 180).click().perform()
        wait_for(lambda: browser.find_element(By.ID, "map-trajectory").get_attribute("data-loaded") == "1", 120,
                 "the cell's trajectory")
        assert "x_s1 = 1.1" in browser.find_element(By.ID, "map-traj-what").text
        assert browser.find_element(By.ID, "map-traj-evidence").text.startswith("stored: ")
        shown = browser.execute_script("return arguments[0].getBoundingClientRect().width",
                                       browser.find_element(By.ID, "map-trajectory"))
        assert shown > 700, shown  # the one-axis view's size (760 px and up), not held to 640
        for fig in ("fractions", "branches", "bifurcation", "rates"):
            wait_for(lambda: browser.find_element(By.ID, "map-slice-" + fig).get_attribute("data-loaded") == "1",
                     120, fig)
        time.sleep(0.5)
        browser.save_screenshot(str(svc.data / "page-map.png"))
        print(f"screenshot: {svc.data / 'page-map.png'}")
    finally:
        browser.quit()
        shutil.rmtree(profile, ignore_errors=True)
