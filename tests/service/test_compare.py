"""GET /compare and Client.compare over real HTTP (uvicorn, its LocalCluster, SQLite): two
small studies of one scan parameter on one 4 x 4 grid (a model variant: another eps1, and
another scan range), checked against what their stores hold; the refusals at their fields."""

from __future__ import annotations

import copy
import re

import httpx
import numpy as np
import pytest

from api.client import Client, ServiceError
from helpers import SMALL_SPEC
from pgtcore.vocabulary import LABEL_NAMES, attractor_name

BASE = copy.deepcopy(SMALL_SPEC)
BASE["grid"] = {"x": {"coord": "x_s", "num": 4}, "y": {"coord": "v_s", "num": 4}}
BASE["store"] = {"chunk_scan": 1, "chunk_x": 4, "chunk_y": 4}


def variant(**changes) -> dict:
    spec = copy.deepcopy(BASE)
    for key, value in changes.items():
        spec[key] = value
    return spec


@pytest.fixture(scope="module")
def studies(service):
    client = Client(service.url)
    a = client.submit(variant(scan={"name": "omega", "values": [4.4, 4.3, 4.2]}), key="compare-a")
    b = client.submit(variant(params={**BASE["params"], "eps1": 0.2}, scan={"name": "omega", "values": [4.3, 4.2, 4.1]}),
                      key="compare-b")
    coarse = client.submit(variant(scan={"name": "omega", "values": [4.3]},
                                   grid={"x": {"coord": "x_s", "num": 4}, "y": {"coord": "v_s", "num": 3}}),
                           key="compare-coarse")
    for sid in (a, b, coarse):
        assert client.wait(sid, timeout=300, progress=False)["state"] == "done"
    return client, a, b, coarse


def expected_responses(client: Client, sid: str, value: float) -> tuple[np.ndarray, np.ndarray]:
    """The stored labels at `value` and each cell's response, from the store and catalogue."""
    remote = client.open(sid)
    labels = remote.label.sel(omega=value).values
    names = {int(r.label): attractor_name(int(r.motion), int(r.period)) for r in client.attractors(sid, value).itertuples()}
    names.update(LABEL_NAMES)
    return labels, np.vectorize(names.__getitem__, otypes=[object])(labels)


@pytest.mark.parametrize("value", [4.3, 4.2])
def test_the_basin_difference_is_the_stored_labels_compared_by_response(studies, value):
    client, a, b, _ = studies
    d = client.compare([a, b], "basin", value=value)
    la, ra = expected_responses(client, a, value)
    lb, rb = expected_responses(client, b, value)
    assert d.change.dims == ("x_s1", "v_s1") and d.change.shape == (4, 4) and float(d.omega) == value
    np.testing.assert_array_equal(d[f"label_{a}"].values, la)
    np.testing.assert_array_equal(d[f"label_{b}"].values, lb)
    np.testing.assert_array_equal(d[f"response_{a}"].values.astype(str), ra.astype(str))
    np.testing.assert_array_equal(d[f"response_{b}"].values.astype(str), rb.astype(str))
    np.testing.assert_array_equal(d.change.values, (ra != rb).astype(int))  # every cell computed in both
    assert d.attrs["changed_fraction"] == pytest.approx((ra != rb).mean())
    # at least as many cells changed as the two maps' counts of any one response differ by
    for kind in set(ra.ravel()) | set(rb.ravel()):
        assert int(d.change.sum()) >= abs(int((ra == kind).sum()) - int((rb == kind).sum()))
    print(f"omega {value}: cells whose response changed (eps1 0.14 -> 0.2): {int((ra != rb).sum())} of 16;",
          {str(k): int(n) for k, n in zip(*np.unique(ra.astype(str), return_counts=True))}, "->",
          {str(k): int(n) for k, n in zip(*np.unique(rb.astype(str), return_counts=True))})


def test_fractions_by_response_on_the_union_of_the_scan_ranges(studies):
    client, a, b, _ = studies
    f = client.compare([a, b], "fractions")
    assert list(f.omega.values) == [4.1, 4.2, 4.3, 4.4] and list(f.study.values) == [a, b]
    # a study has no fractions where it has no scan value: NaN there, not 0
    assert np.isnan(f.fraction.sel(study=a, omega=4.1)).all() and np.isnan(f.fraction.sel(study=b, omega=4.4)).all()
    for sid, values in ((a, (4.4, 4.3, 4.2)), (b, (4.3, 4.2, 4.1))):
        for value in values:
            _, responses = expected_responses(client, sid, value)
            kinds, counts = np.unique(responses.astype(str), return_counts=True)
            got = f.fraction.sel(study=sid, omega=value)
            assert float(got.sum()) == pytest.approx(1.0)
            for kind, count in zip(kinds, counts):
                assert float(got.sel(response=kind)) == pytest.approx(count / 16), (sid, value, kind)


def test_bifurcation_overlay_holds_every_stored_attractor_point(studies):
    client, a, b, _ = studies
    p = client.compare([a, b], "bifurcation")
    for sid in (a, b):
        stored = client.open(sid)
        points = stored.attractor_points.sel(coord="x_s1").values
        mine = p.study.values.astype(str) == sid
        assert int(mine.sum()) == int(np.isfinite(points).sum())
        np.testing.assert_allclose(np.sort(p.value.values[mine]), np.sort(points[np.isfinite(points)]))


def test_compared_figures_with_the_publication_options(studies, service):
    client, a, b, _ = studies
    for what, extra in (("fractions", {}), ("bifurcation", {}), ("basin", {"value": 4.2})):
        png = client.compare_plot([a, b], what, dpi=80, **extra)
        assert png[:4] == b"\x89PNG"
        (service.data / f"compare-{what}.png").write_bytes(png)
        svg = client.compare_plot([a, b], what, format="svg", width="85mm", height="60mm", font_size=7,
                                  title="false", **extra).decode()
        width = float(re.search(r'<svg[^>]*width="([0-9.]+)pt"', svg).group(1))
        assert width == pytest.approx(85 / 25.4 * 72, abs=0.5) and "<text" in svg
        assert "where the response differs" not in svg and "basin fractions by response" not in svg
    basin_svg = client.compare_plot([a, b], "basin", format="svg", value=4.2, labels="eps1 0.14,eps1 0.2").decode()
    assert basin_svg.count("<image") == 1  # the map is one raster image in vector output
    assert "eps1 0.2 against eps1 0.14" in basin_svg and a not in basin_svg  # the legend's names, not the ids
    assert a[:8] in client.compare_plot([a, b], "fractions", format="svg").decode()  # default: the id's first 8


def refused(service, status: int, **params) -> list:
    r = httpx.get(f"{service.url}/compare", params=params, timeout=60)
    assert r.status_code == status, r.text
    return r.json()["detail"]


def test_refusals_name_their_field(studies, service):
    client, a, b, coarse = studies
    detail = refused(service, 422, studies=f"{a},{coarse}", what="basin", value=4.3)
    assert detail[0]["loc"] == ["query", "studies"] and "grid y" in detail[0]["msg"]
    # the fractions of two grids compare fine (fractions are shares)
    assert httpx.get(f"{service.url}/compare", params={"studies": f"{a},{coarse}", "what": "fractions",
                                                       "format": "json"}, timeout=60).status_code == 200
    assert "no study nope" in refused(service, 404, studies=f"{a},nope", what="fractions")
    assert refused(service, 422, studies=f"{a},{b}", what="basin")[0]["loc"] == ["query", "value"]
    # 4.4: in a's scan (4.2 .. 4.4), beyond b's (4.1 .. 4.3)
    detail = refused(service, 422, studies=f"{a},{b}", what="basin", value=4.4)
    assert detail[0]["loc"] == ["query", "value"] and "outside the grid" in detail[0]["msg"]
    assert refused(service, 422, studies=f"{a},{b},{coarse}", what="basin", value=4.3)[0]["loc"] == ["query", "studies"]
    assert refused(service, 422, studies=a, what="fractions")[0]["loc"] == ["query", "studies"]
    assert refused(service, 422, studies=f"{a},{a}", what="fractions")[0]["loc"] == ["query", "studies"]
    assert refused(service, 422, studies=f"{a},{b}", what="fractions", widht="85mm")[0]["loc"] == ["query", "widht"]
    assert refused(service, 422, studies=f"{a},{b}", what="phase")[0]["loc"] == ["query", "what"]
    assert refused(service, 422, studies=f"{a},{b}", what="fractions", labels="only one")[0]["loc"] == \
        ["query", "labels"]
    # another scan parameter: refused from the specs, before any store is read
    other = client.submit(variant(params={k: v for k, v in BASE["params"].items() if k != "eps1"},
                                  scan={"name": "eps1", "values": [0.1, 0.12]}), key="compare-eps")
    try:
        detail = refused(service, 422, studies=f"{a},{other}", what="fractions")
        assert detail[0]["loc"] == ["query", "studies"] and "scan different parameters" in detail[0]["msg"]
    finally:
        client.cancel(other)
    with pytest.raises(ServiceError) as err:
        client.compare([a, coarse], "basin", value=4.3)
    assert err.value.status == 422
