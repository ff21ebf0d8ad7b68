"""The orbit_continuation study end to end over real HTTP (uvicorn, its LocalCluster, SQLite,
Zarr): submitted and waited for by the client, its branches read back as JSON, as NetCDF
through the client and drawn as PNG; the JSON and the NetCDF are the same stored numbers, and
the stored branch is pgtcore's continuation from the stored cell."""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from api.client import Client
from api.spec import load_spec
from pgtcore.continuation import continue_orbit
from worker.study import Study

# Fig. 10's variant, where the period-1 orbit doubles at eps ~ 0.0284 (tests/physics/test_continuation.py)
SPEC = {
    "name": "orbit continuation over http",
    "model": "harmonic-frictionless-phase-0",
    "params": {"omega": 2.7},
    "scan": {"name": "eps", "values": [0.02, 0.025, 0.03, 0.035]},
    "grid": {"x": {"coord": "x_s", "start": 1.0, "stop": 1.1, "num": 2},
             "y": {"coord": "v_s", "start": -0.05, "stop": 0.05, "num": 2}},
    "store": {"chunk_scan": 2, "chunk_x": 2, "chunk_y": 2},
    "orbit_continuation": {"starts": [{"at": 0.02, "period": 1}], "ds": 0.002, "ds_max": 0.01, "max_points": 40},
}
PNG = b"\x89PNG\r\n\x1a\n"

pytestmark = pytest.mark.slow  # a service start and a study: ~40 s on this machine


def test_orbit_continuation_through_the_service_and_the_client(service):
    client = Client(service.url)
    sid = client.submit(SPEC, key="orbit-continuation-http")
    final = client.wait(sid, timeout=300, progress=False)
    assert final["state"] == "done", final
    url = f"{service.url}/studies/{sid}/orbit-continuation"

    ds = client.orbit_continuation(sid)  # NetCDF through the client, as xarray
    assert set(ds["branch_period"].values) == {1, 2}  # the start both ways and the doubled branch
    kinds = [str(k) for k in ds["bifurcation_type"].values] if "bifurcation_type" in ds else []
    if not kinds:  # the NetCDF carries the kind as its code
        names = list(ds.attrs["kinds"])
        kinds = [names[int(k)] for k in ds["bifurcation_kind"].values]
    assert "period-doubling" in kinds
    pd = float(ds["bifurcation_value"].values[kinds.index("period-doubling")])
    assert 0.028 < pd < 0.029

    got = httpx.get(url, timeout=60)
    assert got.status_code == 200
    body = got.json()
    assert body["parameter"] == ["eps1", "eps2"]
    assert [b["period"] for b in body["branches"]] == [int(p) for p in ds["branch_period"].values]
    for b in body["branches"]:  # the JSON and the NetCDF hold the same stored numbers
        np.testing.assert_array_equal(np.asarray(b["value"], float),
                                      ds["value"].values[ds["point_branch"].values == b["branch"]])
    pds = [x for x in body["bifurcations"] if x["type"] == "period-doubling"]
    assert pds and abs(pds[0]["value"] - pd) < 1e-15 and pds[0]["tolerance"] <= 1e-6

    # what the service stored is pgtcore's branch from the stored start cell
    study = Study.from_spec(load_spec(SPEC))
    first = ds["orbit_state"].values[ds["point_branch"].values == 0][0]
    direct = continue_orbit(study.params_at(0), first, 1, ("eps1", "eps2"), (0.02, 0.035), ds=0.002, ds_max=0.01,
                            max_points=40)
    np.testing.assert_allclose(ds["value"].values[ds["point_branch"].values == 0], direct.values, atol=1e-12)

    figures = {}
    for params in ({"view": "branches"}, {"view": "branches", "y_range": "grid"}, {"view": "curves"}):
        r = httpx.get(url, params={**params, "format": "png", "dpi": 60}, timeout=120)
        assert r.status_code == 200 and r.headers["content-type"] == "image/png", (params, r.text[:200])
        assert r.content.startswith(PNG)
        figures[tuple(params.values())] = r.content
    assert figures[("branches",)] != figures[("branches", "grid")]  # the y-range option changes the figure

    bad = httpx.get(url, params={"view": "branches", "y_range": "everything", "format": "png"}, timeout=60)
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"][-1] == "y_range"


# no period-5 orbit from this state (the map settles on the period-1 orbit): no branch
NO_BRANCH = {**SPEC, "name": "orbit continuation with no branch",
             "orbit_continuation": {"starts": [{"at": 0.02, "period": 5, "state": {"x_s": 20.0, "v_s": 5.0}}],
                                    "ds": 0.002, "ds_max": 0.01, "max_points": 40}}


def test_a_continuation_that_finds_no_branch_is_an_answer_not_a_failure(service):
    """The study ends done with its grid; the JSON and the NetCDF answer 200 with an empty
    result, the status and the reason (what was tried, why nothing was found); a figure of
    nothing is a 409 with that reason; never a 500."""
    client = Client(service.url)
    sid = client.submit(NO_BRANCH, key="orbit-continuation-no-branch")
    final = client.wait(sid, timeout=300, progress=False)
    assert final["state"] == "done", final
    url = f"{service.url}/studies/{sid}/orbit-continuation"

    got = httpx.get(url, timeout=60)
    assert got.status_code == 200, got.text[:300]
    body = got.json()
    assert body["status"] == "no-branch" and body["branches"] == [] and body["bifurcations"] == []
    assert "no period-5 orbit found by Newton" in body["reason"] and "found a period-1 orbit" in body["reason"]
    assert [f["direction"] for f in body["failures"]] == ["up", "down"]
    assert all(t["tried"] == "Newton from the given state" for t in body["tried"])

    nc = httpx.get(url, params={"format": "netcdf"}, timeout=60)
    assert nc.status_code == 200 and nc.content[:4] == b"\x89HDF"
    ds = client.orbit_continuation(sid)
    assert ds.attrs["status"] == "no-branch" and ds.sizes.get("branch", 0) == 0

    for view in ("branches", "curves"):
        fig = httpx.get(url, params={"view": view, "format": "png", "dpi": 60}, timeout=60)
        assert fig.status_code == 409 and "no period-5 orbit" in fig.json()["detail"], (view, fig.text[:300])

    # the grid is kept and answers as in any study
    assert httpx.get(f"{service.url}/studies/{sid}/bifurcation", params={"format": "json"},
                     timeout=60).status_code == 200


def test_a_start_invalid_on_its_face_is_refused_at_submit(service):
    bad = {**NO_BRANCH, "orbit_continuation": {"starts": [{"at": 0.02, "period": 40}]}}
    r = httpx.post(f"{service.url}/studies", json={"spec": bad}, timeout=60)
    assert r.status_code == 422, r.text[:300]
    loc = [str(part) for part in r.json()["detail"][0]["loc"]]
    assert loc[-4:] == ["orbit_continuation", "starts", "0", "period"], r.json()
    assert "max_period" in r.json()["detail"][0]["msg"]
