"""The orbit continuation of a study: spec -> run_study on a real LocalCluster -> the study's
Zarr store, read back with xarray; the stored branch equals pgtcore's continuation."""

from __future__ import annotations

import numpy as np
import pytest
from distributed import Client, LocalCluster
from pydantic import ValidationError

import pgtcore
from api.spec import load_spec
from pgtcore.continuation import continue_orbit
from worker import queries
from worker.run.campaign import run_study
from worker.study import SpecError, Study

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
