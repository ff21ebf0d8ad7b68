"""A two-parameter study (spec scan2) end to end over real HTTP (uvicorn, its LocalCluster,
SQLite, Zarr): submitted and waited for by the client, its map read back as JSON, as NetCDF
through the client and drawn as PNG/SVG; the JSON, the NetCDF and the store hold the same
cells, and the study's own two-parameter curve (orbit continuation, period doubling in eps
continued in omega) is drawn over the map where it lies."""

from __future__ import annotations

import httpx
import numpy as np
import pytest
import xarray as xr

from api.client import Client
import figures
from service import render
from pgtcore.vocabulary import name_of_response
from worker import queries

# Fig. 10's variant (tests/service/test_orbit_continuation_http.py): at omega = 2.7 the
# period-1 orbit doubles at eps ~ 0.0284; here a map over eps x omega, and the doubling
# continued in omega (the map's second axis)
SPEC = {
    "name": "map over http",
    "model": "harmonic-frictionless-phase-0",
    "scan": {"name": "eps", "values": [0.02, 0.025, 0.03, 0.035]},
    "scan2": {"name": "omega", "values": [2.7, 2.75]},
    "grid": {"x": {"coord": "x_s", "start": 1.0, "stop": 1.1, "num": 2},
             "y": {"coord": "v_s", "start": 0.0, "stop": 0.0, "num": 1}},
    "store": {"chunk_scan": 3, "chunk_x": 2, "chunk_y": 1},
    "orbit_continuation": {"starts": [{"at": 0.02, "period": 1}], "ds": 0.002, "ds_max": 0.01, "max_points": 40,
                           "switch": False,
                           "curves": [{"kind": "period-doubling", "second": "omega", "start": 2.68, "stop": 2.77,
                                       "max_points": 6, "max_curves": 1}]},
}
PNG = b"\x89PNG\r\n\x1a\n"

pytestmark = pytest.mark.slow  # a service start and a study with its continuation: ~1 min on this machine


def test_two_parameter_map_through_the_service_and_the_client(service):
    client = Client(service.url)
    sid = client.submit(SPEC, key="map-http")
    final = client.wait(sid, timeout=600, progress=False)
    assert final["state"] == "done", final
    store = str(service.data / "studies" / f"{sid}.zarr")
    url = f"{service.url}/studies/{sid}/map"

    m = client.map(sid)  # NetCDF through the client, as xarray
    assert m.response.dims == ("omega", "eps", "x_s1", "v_s1")
    assert m.omega.values.tolist() == [2.7, 2.75] and m.eps.values.tolist() == [0.02, 0.025, 0.03, 0.035]
    stored = xr.open_zarr(store)  # the store: flattened scan_point, scan2-major
    for j in range(2):
        for i in range(4):
            k = j * 4 + i
            assert float(stored.eps[k]) == m.eps.values[i] and float(stored.omega[k]) == m.omega.values[j]
            np.testing.assert_array_equal(m.response.values[j, i],
                                          queries.response_codes(stored.motion.values[k], stored.period.values[k]))
            np.testing.assert_array_equal(m.n_attractors.values[j, i], stored.n_attractors.values[k])
    # the period doubling between eps 0.025 and 0.03 at omega 2.7: period 1 before, 2 after (the
    # other initial value there is undetermined at the default budget)
    assert set(m.response.values[0, 0].ravel().tolist()) == {1} and 2 in m.response.values[0, 3]

    exported = client.export(sid)  # the whole study as NetCDF: the cube, as the client's open gives it
    opened = client.open(sid)  # lazily over /zarr
    for ds in (exported, opened):
        assert ds.motion.dims == ("omega", "eps", "x_s1", "v_s1") and "attractor_omega" in ds.coords
        np.testing.assert_array_equal(ds.period.values, m.period.values)

    body = httpx.get(url, timeout=60).json()
    np.testing.assert_array_equal(np.asarray(body["response"]), m.response.values)
    np.testing.assert_allclose(np.asarray(body["dsr"], float), m.dsr.values)
    # the vocabulary's names (pgtcore.vocabulary.name_of_response), as the flags give them to xarray
    assert body["response_codes"] == {str(c): name_of_response(c) for c in m.response.attrs["flag_values"]}
    assert body["response_codes"]["1"] == "P1" and body["response_codes"]["-4"] == "quasi-periodic"
    assert m.response.attrs["flag_meanings"].split()[0] == "chaotic" and body["colors"]["-5"] == figures.MAP_CLASS_COLORS[-5]
    one = httpx.get(url, params={"x": 1.1, "y": 0.0}, timeout=60).json()
    assert np.asarray(one["response"]).shape == (2, 4, 1, 1)

    for view in ("response", "coexistence", "dsr"):
        png = httpx.get(url, params={"view": view, "format": "png", "width": "120mm", "title": "false"}, timeout=120)
        assert png.status_code == 200 and png.content.startswith(PNG), (view, png.text[:200])
    svg = httpx.get(url, params={"format": "svg"}, timeout=120)
    assert svg.status_code == 200 and b"<svg" in svg.content and b">P1<" in svg.content  # text stays text (the legend says P1, the vocabulary's name)
    assert httpx.get(url, params={"x": 5.0}, timeout=30).json()["detail"][0]["loc"] == ["query", "x"]
    assert httpx.get(url, params={"view": "basins"}, timeout=30).status_code == 422
    basin = httpx.get(f"{service.url}/studies/{sid}/basin", params={"value": 0.02}, timeout=30)
    assert basin.status_code == 422 and basin.json()["detail"][0]["loc"] == ["query", "value2"]  # one eps value is not a point
    assert httpx.get(url, params={"widht": "3in"}, timeout=30).json()["detail"][0]["loc"] == ["query", "widht"]

    # the study's own curve: in the map's plane (eps, omega), drawn over the map
    curves = queries.map_curves(store, "eps", "omega", ("omega",))
    assert len(curves) == 1 and curves[0]["type"] == "period-doubling" and len(curves[0]["eps"]) >= 2
    start = int(np.argmin(np.abs(curves[0]["omega"] - 2.7)))  # the located doubling the curve starts from
    assert abs(curves[0]["omega"][start] - 2.7) < 1e-9 and 0.028 < curves[0]["eps"][start] < 0.029
    panels = render.map_panels(queries.parameter_map(store), "response")

    def drawn(with_curves: bool) -> tuple[np.ndarray, object]:
        fig, axes = figures.draw_map("response", m.eps.values, m.omega.values, panels, "eps", "omega", "",
                                     figures.Output("png", 100, title=False), curves=curves if with_curves else [],
                                     curve_keys=("eps", "omega"))
        fig.canvas.draw()
        image = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)
        figures.plt.close(fig)
        return image, axes[0][0]

    over, ax = drawn(True)
    under, _ = drawn(False)
    checked = 0
    for e, w in zip(curves[0]["eps"], curves[0]["omega"]):
        if not (2.675 < w < 2.775):
            continue
        px, py = ax.transData.transform((e, w))
        r, c = int(round(over.shape[0] - py)), int(round(px))
        near = over[r - 1:r + 2, c - 1:c + 2].max(axis=-1)
        assert near.min() < 60, (e, w, near)  # the curve's black line passes within a pixel
        assert under[r - 1:r + 2, c - 1:c + 2].max(axis=-1).min() > 60  # not the map itself
        checked += 1
    assert checked >= 1
