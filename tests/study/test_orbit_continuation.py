"""The orbit continuation of a study: spec -> run_study on a real LocalCluster -> the study's
Zarr store, read back with xarray; the stored branch equals pgtcore's continuation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml
from distributed import Client, LocalCluster
from pydantic import ValidationError

import pgtcore
from api.spec import load_spec
from pgtcore.continuation import continue_orbit
from worker import queries
from worker.run import orbit_continuation
from worker.run.campaign import run_study
from worker.store import StudyStore
from worker.study import SpecError, Study

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "orbit_continuation.yaml"
SPEC = {
    "model": "harmonic-frictionless-phase-0",
    "scan": {"name": "eps", "values": [0.02, 0.025, 0.03, 0.035]},
    "grid": {"x": {"coord": "x_s", "start": 1.0, "stop": 1.1, "num": 2},
             "y": {"coord": "v_s", "start": -0.05, "stop": 0.05, "num": 2}},
    "store": {"chunk_scan": 2, "chunk_x": 2, "chunk_y": 2},
    "orbit_continuation": {"starts": [{"at": 0.02, "period": 1}], "ds": 0.002, "ds_max": 0.01, "max_points": 40,
                           "curves": [{"kind": "period-doubling", "second": "F", "start": 0.17, "stop": 0.19,
                                       "max_points": 4, "max_curves": 1}]},
}


def test_bad_continuation_input_names_the_field():
    def error_at(change: dict) -> tuple:
        spec = {**SPEC, "orbit_continuation": {**SPEC["orbit_continuation"], **change}}
        with pytest.raises((ValidationError, SpecError)) as err:
            Study.from_spec(spec)
        if isinstance(err.value, SpecError):
            return tuple(err.value.field.replace("[", ".").replace("]", "").split("."))
        return tuple(str(p) for p in err.value.errors()[0]["loc"])

    assert error_at({"starts": [{"at": 0.5}]}) == ("orbit_continuation", "starts", "0", "at")
    assert error_at({"ds": 0.5})[-1] == "ds"
    assert error_at({"starts": [{"at": 0.02, "state": {"q": 1.0}}]})[-1] == "state"
    assert error_at({"curves": [{"kind": "fold", "second": "eps", "start": 0.1, "stop": 0.2}]})[-1] == "second"
    assert error_at({"curves": [{"kind": "fold", "second": "z_sun", "start": 0.1, "stop": 0.2}]})[-1] == "second"
    assert error_at({"curves": [{"kind": "hopf", "second": "F", "start": 0.1, "stop": 0.2}]})[-1] == "kind"
    # starts that cannot work on their face, refused at submit: no stored cell has a period the
    # grid did not search for; Newton is not started beyond the divergence bound
    assert error_at({"starts": [{"at": 0.02, "period": 40}]}) == ("orbit_continuation", "starts", "0", "period")
    assert error_at({"starts": [{"at": 0.02, "state": {"x_s": 2e3}}]}) == ("orbit_continuation", "starts", "0",
                                                                          "state")
    Study.from_spec({**SPEC, "orbit_continuation": {"starts": [{"at": 0.02, "period": 40, "state": {"x_s": 1.0}}]}})


def test_example_spec_is_valid():
    """examples/orbit_continuation.yaml loads and validates (it is run in
    test_example_runs_and_finds_the_events)."""
    study = Study.from_spec(load_spec(EXAMPLE))
    oc = study.spec.orbit_continuation
    assert oc is not None and oc.starts[0].at == 0.005 and study.scan_values.min() == 0.005
    assert study.scan_values.max() == 0.1 and study.base.omega == 2.7


# a start from which Newton finds no period-5 orbit (from the state it stalls, after the map
# settles it finds the period-1 orbit, which is refused): the study ends done
NO_BRANCH = {**SPEC, "orbit_continuation": {"starts": [{"at": 0.02, "period": 5, "state": {"x_s": 20.0, "v_s": 5.0}}],
                                            "ds": 0.002, "ds_max": 0.01, "max_points": 40}}


@pytest.mark.slow
def test_no_branch_study_is_done_with_its_grid_and_the_reason(tmp_path, monkeypatch):
    url = str(tmp_path / "none.zarr")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_study(url, NO_BRANCH, client=client)
    grid = queries.open_study(url)
    assert (grid.motion.values >= 0).all()  # every cell of the grid computed and kept
    ds = queries.orbit_continuation(url)
    assert ds.attrs["complete"] and ds.attrs["status"] == "no-branch"
    assert "no period-5 orbit found by Newton" in ds.attrs["reason"]
    assert "found a period-1 orbit, not a period-5 one" in ds.attrs["reason"]  # why Newton found nothing
    failures = json.loads(ds.attrs["failures"])
    assert [f["direction"] for f in failures] == ["up", "down"] and failures[0]["tried"] == "Newton from the given state"
    assert ds.sizes["branch"] == 0 and ds.sizes["point"] == 0 and ds.sizes["bifurcation"] == 0
    assert ds["bifurcation_state"].shape == (0, 12) and ds["orbit_state"].shape == (0, 12)
    queries.write_netcdf(ds.drop_vars(["bifurcation_type", "curve_type"]), str(tmp_path / "none.nc"))
    back = xr.open_dataset(tmp_path / "none.nc", engine=queries.NETCDF_ENGINE)
    assert back.attrs["status"] == "no-branch" and back.sizes.get("branch", 0) == 0

    # any other failure of the post-processing step is recorded, not raised: the grid stays
    def broken(study, store, on_step=None):  # compute's signature (on_step: the continuation phase's progress)
        raise RuntimeError("a bug")

    monkeypatch.setattr(orbit_continuation, "compute", broken)
    summary = orbit_continuation.run(url)
    assert summary["status"] == "failed" and "RuntimeError: a bug" in summary["reason"]
    ds = queries.orbit_continuation(url)
    assert ds.attrs["status"] == "failed" and "a bug" in ds.attrs["reason"]
    assert (queries.open_study(url).motion.values >= 0).all()


@pytest.mark.slow
def test_example_runs_and_finds_the_events(tmp_path):
    """The example end to end: the default step control finds the issue-29 sequence on the
    P1 branch (tests/physics/test_continuation_events.py checks it against a fine run)."""
    url = str(tmp_path / "example.zarr")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_study(url, yaml.safe_load(EXAMPLE.read_text()), client=client)
    ds = queries.orbit_continuation(url)
    assert ds.attrs["status"] == "ok"
    first = ds["bifurcation_branch"].values == 0
    kinds = [str(k) for k in ds["bifurcation_type"].values[first]]
    assert kinds == ["grazing", "neimark-sacker", "grazing", "neimark-sacker", "period-doubling"], kinds
    pd = float(ds["bifurcation_value"].values[first][-1])
    assert abs(pd - 0.038257) < 1e-5
    evidence = json.loads(ds.attrs["bifurcation_evidence"])
    ns = [e for e, k in zip(evidence, kinds) if k == "neimark-sacker"]
    assert [(e["unstable_left"], e["unstable_right"]) for e in ns] == [(0, 2), (2, 0)]
    tried = json.loads(ds.attrs["tried"])
    assert any("bifurcation" in t for t in tried)  # the period doubling was switched at (or why not)


@pytest.mark.slow
def test_study_stores_the_branches_pgtcore_computes(tmp_path):
    url = str(tmp_path / "oc.zarr")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_study(url, SPEC, client=client)
    ds = queries.orbit_continuation(url)
    assert ds.attrs["complete"] and list(ds.attrs["parameter"]) == ["eps1", "eps2"]
    periods = ds["branch_period"].values
    assert set(periods) == {1, 2}  # the start both ways and the doubled branch
    kinds = list(ds["bifurcation_type"].values)
    assert "period-doubling" in kinds
    # the stored up-branch equals pgtcore's continuation from the stored cell
    study = Study.from_spec(load_spec(SPEC))
    root_state = ds["orbit_state"].values[ds["point_branch"].values == 0][0]
    p = study.params_at(0)
    direct = continue_orbit(p, root_state, 1, ("eps1", "eps2"), (0.02, 0.035), ds=0.002, ds_max=0.01, max_points=40)
    stored = ds["value"].values[ds["point_branch"].values == 0]
    np.testing.assert_allclose(stored, direct.values, atol=1e-12)
    pd_stored = ds["bifurcation_value"].values[np.array(kinds) == "period-doubling"][0]
    pd_direct = next(b.value for b in direct.bifurcations if b.kind == "period-doubling")
    assert abs(pd_stored - pd_direct) < 1e-12
    assert len(ds["curve_value"]) >= 2 and list(ds["curve_type"].values) == ["period-doubling"]
    # the PD curve in (eps, F) passes through the start's PD at F = 0.18
    at = np.argmin(np.abs(ds["curve_value2"].values - 0.18))
    assert abs(ds["curve_value"].values[at] - pd_stored) < 1e-6
    assert pgtcore.Params  # the store is pgtcore-independent to read (xarray only above)


def test_an_empty_result_is_written_and_read_back(tmp_path):
    """No grid computed, no Newton: the store laid out, an empty continuation written (what
    raised 'cannot reshape array of size 0' and then KeyError 'bifurcation_kind' before) and
    read back as an empty result with its reason; a half-written group is not a result."""
    from worker.store import StudyStore

    url = str(tmp_path / "empty.zarr")
    store = StudyStore(url)
    store.create(Study.from_spec(NO_BRANCH))
    group = store.group("r+").require_group(orbit_continuation.GROUP)  # an interrupted write: no arrays
    with pytest.raises(queries.NotComputed):
        queries.orbit_continuation(url)
    del group
    failure = {"start": 0, "direction": "up", "field": "x0", "message": "no period-5 orbit found by Newton"}
    orbit_continuation.write(store, orbit_continuation.Result(failures=[failure]), 12)
    ds = queries.orbit_continuation(url)
    assert ds.attrs["status"] == "no-branch" and ds.attrs["reason"] == "start 0 (up): no period-5 orbit found by Newton"
    assert ds["bifurcation_state"].shape == (0, 12) and list(ds["bifurcation_type"].values) == []
    assert json.loads(ds.attrs["failures"]) == [failure]


def final_of(seen: list[dict]) -> dict:
    return {p["name"]: p for p in seen[-1]["phases"]}["continuation"]


@pytest.mark.slow  # a LocalCluster, the grid and the continuation: ~30 s on this machine
def test_the_continuation_phase_has_its_own_progress(tmp_path, monkeypatch):
    """The campaign's last phase, `continuation`, as the status shows it (Activity.as_dict,
    what the registry keeps): entered after integrating, labelling and sealing are done, its
    steps (branches, switches, curves) counted from the worker's live reports while the task
    runs, done with all of them at the end."""
    from worker.run import campaign

    monkeypatch.setattr(campaign, "EMIT_SECONDS", 0.0)  # every report reaches on_progress
    seen: list[dict] = []
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_study(str(tmp_path / "oc.zarr"), SPEC, client=client,
                  on_progress=lambda p: seen.append(p.activity.as_dict()))
    names = [s["phase"] for i, s in enumerate(seen) if i == 0 or s["phase"] != seen[i - 1]["phase"]]
    order = ["integrating", "labelling", "sealing", "continuation"]
    work = [n for n in names if n]
    assert work == sorted(work, key=order.index) and work[0] == "integrating", names
    assert names[-2:] == ["continuation", None], names  # then every phase done
    during = [{p["name"]: p for p in s["phases"]} for s in seen if s["phase"] == "continuation"]
    assert during, names
    for phases in during:
        assert phases["continuation"]["state"] == "running" and phases["continuation"]["unit"] == "steps"
        assert all(phases[n]["state"] == "done" for n in ("integrating", "labelling", "sealing")), phases
    steps = [(p["continuation"]["done"], p["continuation"]["total"]) for p in during]
    assert [d for d, _ in steps] == sorted(d for d, _ in steps)  # never backwards
    assert max(t for _, t in steps) >= 2, steps  # the branch and its curve at least: counted, not one lump
    # within a step, its own points: what the polls saw of the first branch (step 0, eps from
    # 0.02 up to the scan's 0.035; the polls are 0.2 s apart, so how many they see is the
    # machine's speed: 1-2 here) is consistent, and the worker tells every point (counted below)
    inside = [p["continuation"]["step"] for p in during if p["continuation"]["done"] == 0 and "step" in p["continuation"]]
    branch = [s for s in inside if s["kind"] == "branch"]
    assert all(s["parameter"] == "eps" and s["start"] == 0.02 and s["bound"] in (0.02, 0.035)
               and 0.02 - 1e-12 <= s["value"] <= 0.035 + 1e-12 and 2 <= s["points"] <= s["max_points"] == 40
               for s in branch), branch
    assert "step" not in final_of(seen), final_of(seen)
    store = StudyStore(str(tmp_path / "oc.zarr"))
    told: list[tuple[int, dict | None]] = []
    again = orbit_continuation.compute(store.study(), store, lambda done, total, step=None: told.append((done, step)))
    first = [s for d, s in told if d == 0 and s is not None]
    assert [s["points"] for s in first] == list(range(2, len(again.branches[0]) + 1))
    assert [s["value"] for s in first] == list(again.branches[0].values[1:])
    final = final_of(seen)
    assert final["state"] == "done" and final["done"] == final["total"] >= 2, final
    assert queries.orbit_continuation(str(tmp_path / "oc.zarr")).attrs["complete"]
