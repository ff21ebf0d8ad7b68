"""The campaign engine on a real LocalCluster (worker processes) and real Zarr stores."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from distributed import Client, LocalCluster

import pgtcore
from api.spec import load_spec
from worker.run.campaign import pending_blocks, run_study
from worker import queries
from worker.store import StudyStore
from worker.study import SpecError, Study

from helpers import direct

ROOT = Path(__file__).resolve().parents[2]

SMALL = {
    # the Sect. 4.2 regime on the tooth model these campaign tests were measured with: under
    # the default internal model some of these short-budget cells (n_transient 60) stay
    # undetermined (label -3), which the machinery handles but the label checks below exclude
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1, "ring_tooth": "external-equivalent"},
    "scan": {"name": "omega", "values": [4.4, 4.2]},
    "grid": {"x": {"coord": "x_s", "num": 6}, "y": {"coord": "v_s", "num": 5}, "planets": "all"},
    "integration": {"n_transient": 60, "n_record": 16, "steps_per_period": 128},
    "store": {"chunk_scan": 1, "chunk_x": 4, "chunk_y": 4},
}


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as c:
        yield c




def test_study_equals_direct_evaluation(client, tmp_path):
    url = str(tmp_path / "study.zarr")
    progress = run_study(url, SMALL, client=client)
    assert progress.cells_done == 60 and progress.blocks_done == progress.blocks_total
    ds = queries.open_study(url)
    assert ds.attrs["spec"]["scan"]["values"] == [4.4, 4.2]
    for k in range(2):
        r = direct(SMALL, k)
        nx, ny = 6, 5
        assert np.array_equal(ds.period.values[k].ravel(), r.period)
        assert np.array_equal(ds.motion.values[k].ravel(), r.motion)
        np.testing.assert_array_equal(ds.poincare.values[k].reshape(nx * ny, 16, 2), r.poincare[:, :, [0, 3]])
        np.testing.assert_array_equal(ds.dsr.values[k].ravel(), r.dsr)
    assert pending_blocks(Study.from_spec(SMALL), StudyStore(url)) == []
    # post-processing: every cell labelled, tables and queries in place
    assert (ds.label.values >= 0).all() or (ds.label.values[ds.label.values < 0] == -2).all()
    assert ds.n_attractors.values.min() >= 1
    fractions = queries.catalogue(ds, 0).fraction.sum()
    assert fractions == pytest.approx(1.0 - np.mean(ds.label.values[0] == -2))
    basin = queries.basin(url, 4.35)  # the view's names: the scanned parameter, the grid's state coordinates
    assert basin.dims == ("x_s1", "v_s1") and basin.shape == (6, 5) and float(basin.omega) == 4.4
    assert queries.bifurcation(url, x=0.0, y=0.0).dims == ("omega", "record")
    assert queries.dsr_curve(url).dims == ("branch", "omega")
    assert set(queries.events(url).columns) >= {"scan", "kind", "branch_from", "branch_to", "fraction"}
    with pytest.raises(FileExistsError):
        run_study(url, SMALL, client=client)


def test_continuation_follows_each_cell_along_the_scan(client, tmp_path):
    """Each cell's stored state at one scan value seeds it at the next: from the stored seeds,
    one evaluate call per column and scan value gives the stored results, bit for bit, for
    every cell the dynamics determines.

    Two cells of each column wander on a chaotic set for the whole budget at eps 0.005
    (5,017 periods at lambda T 0.043: ~20 predictability horizons) before a P3 orbit takes
    them, so the point of the cycle they end on is set by the last bit of every step, and in 3
    of about 10 suite runs (2026-12-24/25) one process, a Dask worker or this test's, ended one
    of them on another point of the same cycle than every other process did (transient 5,016
    or 5,018 against 5,017). What differs between those processes is not found (docs/kernel.md,
    "Bit-identity across processes and machines"). Of a cell that used its whole budget the
    claim is therefore its class and period; the next scan value starts from whatever it
    stored, and is compared bit for bit again. (At eps 0.02 many cells end as a transient
    chaotic set at the budget: undetermined, compared by class too.)"""
    spec = {**SMALL, "mode": "continuation", "scan": {"name": "eps", "values": [0.005, 0.01, 0.02]},
            "params": {}, "store": {"chunk_scan": 2, "chunk_x": 3, "chunk_y": 5}}
    url = "file://" + str(tmp_path / "cont.zarr")  # an fsspec URL, not a plain path
    run_study(url, spec, client=client)
    ds = queries.open_study(url)
    assert queries.dataset(url).label.dims == ("eps", "x_s1", "v_s1")  # an alias scan names its dim too
    study = Study.from_spec(spec)
    settings = study.spec.integration.kernel_settings()
    budget = study.spec.integration.transient_budget
    wandered_cells = 0
    for xs in (slice(0, 3), slice(3, 6)):  # the column blocks, each a chain along the scan
        start = study.initial_states(xs, slice(0, 5))
        seed = start
        for k in range(3):
            stored = ds.final_state.values[k, xs].reshape(15, -1)
            r = pgtcore.evaluate(study.params_at(k), seed, parallel=False, **settings)
            wandered = ds.transient_periods.values[k, xs].ravel() >= budget  # on a chaotic set the whole budget
            wandered_cells += int(wandered.sum())
            where = f"scan index {k}, columns {xs}: stored {ds.transient_periods.values[k, xs].ravel()} periods, " \
                    f"direct {r.transient_periods}"
            np.testing.assert_array_equal(stored[~wandered], r.final_state[~wandered], err_msg=where)
            for name in ("motion", "period"):
                np.testing.assert_array_equal(ds[name].values[k, xs].ravel()[wandered], r[name][wandered], err_msg=where)
            bad = ~np.isfinite(stored).all(axis=1)
            seed = np.where(bad[:, None], start, stored)  # what the worker seeded the next scan value with
    # both kinds: here 33 of the 90 used their budget (4 at eps 0.005, the others transient
    # chaos at eps 0.02, stored undetermined), so 57 are compared bit for bit
    assert 0 < wandered_cells <= 45


def test_spec_errors_name_the_field():
    with pytest.raises(SpecError) as err:
        Study.from_spec({**SMALL, "params": {"zeta_s": -1.0}})
    assert err.value.field == "params.zeta_s"
    with pytest.raises(SpecError) as err:
        Study.from_spec({**SMALL, "params": {"bogus": 1.0}})
    assert err.value.field == "params.bogus"
    with pytest.raises(SpecError) as err:
        Study.from_spec({**SMALL, "scan": {"name": "omega", "values": [1.0, -2.0]}})
    assert err.value.field == "scan.values[1]"
    with pytest.raises(ValueError, match="max_cells"):
        load_spec({**SMALL, "max_cells": 10})
    yaml_text = (ROOT / "tests" / "data" / "paper_fig14.yaml").read_text()
    spec = load_spec(yaml_text)
    assert spec.shape == (500, 60, 60) and spec.scan.array()[0] == 5.0


def test_partial_or_empty_markers_do_not_count_as_done(tmp_path):
    url = str(tmp_path / "markers.zarr")
    store = StudyStore(url)
    store.create(Study.from_spec(SMALL))
    store.mark_done((0, 0, 0), {"cells": 16})
    (tmp_path / "markers.zarr" / "progress" / "0.1.0").write_text("")  # a writer killed mid-write
    (tmp_path / "markers.zarr" / "progress" / "1.0.0.partial-abc").write_text('{"cells": 16}')
    assert store.done_blocks() == {(0, 0, 0)}
    assert [info["cells"] for info in store.block_info()] == [16]


def _pgt(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "service.cli", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_resume_after_killing_the_client_process(tmp_path):
    spec_file = tmp_path / "study.json"
    spec = {**SMALL, "scan": {"name": "omega", "values": [4.4, 4.3, 4.2, 4.1]},
            "integration": {"n_transient": 150, "n_record": 16, "steps_per_period": 128, "early_stop": False}}
    import json
    spec_file.write_text(json.dumps(spec))
    url = str(tmp_path / "killed.zarr")
    proc = _pgt("run", str(spec_file), "--store", url, "--workers", "2")
    store = StudyStore(url)
    deadline = time.time() + 240
    while time.time() < deadline:
        if (tmp_path / "killed.zarr" / "progress").exists() and len(store.done_blocks()) >= 2:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the client, its local cluster and workers: gone
    proc.wait()
    done = store.done_blocks()
    total = len(Study.from_spec(spec).blocks())
    assert 2 <= len(done) < total
    marked = {b: os.path.getmtime(store._marker(b)) for b in done}
    resumed = _pgt("run", "--resume", "--store", url, "--workers", "2")
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err.decode()
    assert len(store.done_blocks()) == total
    assert all(os.path.getmtime(store._marker(b)) == t for b, t in marked.items())  # nothing recomputed
    ds = queries.open_study(url)
    for k in (0, 3):
        r = direct(spec, k)
        np.testing.assert_array_equal(ds.poincare.values[k].reshape(30, 16, 2), r.poincare[:, :, [0, 3]])


@pytest.mark.slow  # real processes (20 s-3 min on 2 cores): `make test-slow`
def test_a_killed_worker_loses_nothing(tmp_path):
    spec = {**SMALL, "scan": {"name": "omega", "values": [4.4, 4.3, 4.2, 4.1]},
            "integration": {"n_transient": 150, "n_record": 16, "steps_per_period": 128, "early_stop": False}}
    url = str(tmp_path / "worker.zarr")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as c:
        killed = []

        def kill_one(progress):
            if not killed and progress.blocks_done >= 2:
                pid = next(iter(c.run(os.getpid).values()))
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

        run_study(url, spec, client=c, on_progress=kill_one)
        assert killed
    ds = queries.open_study(url)
    for k in range(4):
        r = direct(spec, k)
        np.testing.assert_array_equal(ds.period.values[k].ravel(), r.period)
        np.testing.assert_array_equal(ds.poincare.values[k].reshape(30, 16, 2), r.poincare[:, :, [0, 3]])


def test_a_period_doubling_along_the_scan_is_a_complete_bifurcation_with_its_type(client, tmp_path):
    """Harmonic stiffness, mu = 0, ring phase 0, omega 2.7 (the orbit tests locate the
    multiplier's passage through -1 between eps 0.028 and 0.029): the study's post-processing
    continues the period-1 orbit by Newton, finds it unstable at 0.029 with a real
    multiplier below -1 and records a complete bifurcation of type period-doubling there,
    with the period-2 orbit continuing the branch."""
    spec = {"params": {"stiffness": "harmonic", "mu_s": 0.0, "mu_r": 0.0, "ring_mesh_phase": 0.0},
            "scan": {"name": "eps", "values": [0.027, 0.028, 0.029]},
            "grid": {"x": {"coord": "x_s", "start": 1.0, "stop": 1.1, "num": 2},
                     "y": {"coord": "v_s", "start": -0.05, "stop": 0.05, "num": 2}},
            "store": {"chunk_scan": 1, "chunk_x": 2, "chunk_y": 2}}
    url = str(tmp_path / "pd.zarr")
    run_study(url, spec, client=client)
    ds = queries.open_study(url)
    assert (ds.period.values[:2] == 1).all() and (ds.period.values[2] == 2).all()
    ev = queries.events(ds)
    assert list(ev.kind) == ["complete"]
    e = ev.iloc[0]
    assert (e.scan_before, e.scan_after, e.type) == (0.028, 0.029, "period-doubling") and e.fraction == 1.0
    cat = [queries.catalogue(ds, k) for k in range(3)]
    assert [len(c) for c in cat] == [1, 1, 1]
    assert cat[0].response[0] == cat[1].response[0] != cat[2].response[0]  # one response continued, then a new one
    assert cat[0].branch[0] == cat[2].branch[0]  # ... on the same branch (the paper's branches)
    assert cat[1].spectral_radius[0] < 1 and cat[2].period[0] == 2


def test_a_store_of_the_previous_format_is_read_only(client, tmp_path):
    url = str(tmp_path / "old.zarr")
    run_study(url, SMALL, client=client)
    import zarr

    group = zarr.open_group(url, mode="r+")
    group.attrs["pgt_study_format"] = 1
    with pytest.raises(ValueError, match="store format 1"):
        StudyStore(url).study()
    assert len(queries.catalogue(queries.open_study(url), 0))  # still readable


def test_a_store_computed_with_another_model_is_not_resumed(client, tmp_path):
    """A store written before a model field existed (here: before `ring_tooth`) resolves to
    another model under this code; resuming would mix two models in one store."""
    url = str(tmp_path / "older-model.zarr")
    run_study(url, SMALL, client=client)
    import zarr

    group = zarr.open_group(url, mode="r+")
    base = json.loads(group.attrs["base_params_json"])
    del base["ring_tooth"]
    group.attrs["base_params_json"] = json.dumps(base)
    with pytest.raises(ValueError, match="ring_tooth"):
        StudyStore(url).study()
    with pytest.raises(ValueError, match="not be resumed|but not resumed"):
        run_study(url, resume=True, client=client)
    assert len(queries.catalogue(queries.open_study(url), 0))  # still readable


def as_format_3(url: str) -> None:
    """Rewrite a store the way format 3 (main before store format 4) laid it out: generic
    axes scan/x/y (the axis arrays under those names, with long_name = the study's name),
    attrs as JSON objects, no index coordinates. Cells and markers untouched."""
    import zarr

    root = Path(url)
    attrs = json.loads((root / "zarr.json").read_text())["attributes"]
    names = json.loads(attrs["dimensions_json"])
    back = {v: k for k, v in names.items()}
    for axis, name in names.items():
        (root / name).rename(root / axis)
    for dim in ("record", "multiplier", "section", "state", "attractor", "event", "point"):
        if (root / dim).exists():
            import shutil

            shutil.rmtree(root / dim)
    for meta in root.glob("*/zarr.json"):
        node = json.loads(meta.read_text())
        node["dimension_names"] = [back.get(d, d) for d in node.get("dimension_names") or []]
        meta.write_text(json.dumps(node))
    plain = {k: v for k, v in attrs.items() if not k.endswith("_json") and k not in (
        "Conventions", "title", "source", "history", "pgt_view", "dimensions_json")}
    plain.update({k[:-5]: json.loads(v) for k, v in attrs.items() if k.endswith("_json") and k != "dimensions_json"})
    plain["pgt_study_format"] = 3
    group = zarr.open_group(url, mode="r+", use_consolidated=False)
    for key in list(group.attrs):
        del group.attrs[key]
    group.attrs.update(plain)
    zarr.consolidate_metadata(zarr.storage.LocalStore(url))


@pytest.mark.slow  # a format-3 store read, 21-47 s
def test_the_store_is_in_the_studys_names_and_a_format_3_store_is_read_only(client, tmp_path):
    url = str(tmp_path / "named.zarr")
    run_study(url, SMALL, client=client)
    raw = xr.open_zarr(url)  # any zarr reader: the study's names, CF attrs NetCDF stores
    view = queries.dataset(url)
    assert {"omega", "x_s1", "v_s1", "record", "state"} <= set(raw.dims) and "scan" not in raw.dims
    assert set(raw.dims) == set(view.dims) and set(raw.variables) <= set(view.variables)
    assert raw.attrs["Conventions"].startswith("CF-") and json.loads(raw.attrs["spec_json"]) == \
        json.loads(StudyStore(url).spec().to_json())
    assert raw.motion.attrs["flag_meanings"].split()[:2] == ["not_computed", "undetermined"]
    assert raw.poincare.attrs["units"] == "D0"
    raw.to_netcdf(tmp_path / "raw.nc", engine="h5netcdf")  # no dict attrs left to refuse
    old = str(tmp_path / "format3.zarr")
    import shutil

    shutil.copytree(url, old)
    as_format_3(old)
    three = xr.open_zarr(old)
    assert "scan" in three.dims and isinstance(three.attrs["spec"], dict)  # what main's format 3 gives
    same = queries.dataset(old)  # read as before: the same view
    assert set(same.dims) == set(view.dims)
    np.testing.assert_array_equal(same.label.values, view.label.values)
    # its cells were judged without fates past the predictability horizon (format 5): it is read,
    # never resumed or migrated into this format
    with pytest.raises(ValueError, match="store format 3.*recompute"):
        StudyStore(old).study()
    from service.cli import main

    assert main(["migrate", old]) != 0


# one block of 6 scan values x 24 cells, each cell its whole transient (fixed): a few seconds
ONE_BLOCK = {"params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
             "scan": {"name": "omega", "values": [4.4, 4.35, 4.3, 4.25, 4.2, 4.15]},
             "grid": {"x": {"coord": "x_s", "num": 6}, "y": {"coord": "v_s", "num": 4}},
             "integration": {"method": "fixed", "n_transient": 600, "n_record": 16, "steps_per_period": 128},
             "store": {"chunk_scan": 6, "chunk_x": 6, "chunk_y": 4}}


def test_a_one_block_study_tells_its_cells_phases_and_eta_as_it_goes(tmp_path, monkeypatch):
    """Progress inside a block (the worker's live/ object, written after every slice here), the
    phases in their order, each reported as it runs, and an ETA that moves with the work.
    Counted, not timed: what the callbacks saw, whatever the machine's speed."""
    from worker.run import campaign

    monkeypatch.setenv("PGT_LIVE_SECONDS", "0")  # the worker processes read it at import
    monkeypatch.setattr(campaign, "EMIT_SECONDS", 0.0)
    seen: list[tuple[str | None, int, int, float | None]] = []
    url = str(tmp_path / "s.zarr")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        run_study(url, ONE_BLOCK, client=client,
                  on_progress=lambda p: seen.append((p.phase, p.cells_done, p.blocks_done, p.eta)))
    total = 6 * 24
    inside = [c for phase, c, blocks, _ in seen if phase == "integrating" and blocks == 0 and 0 < c < total]
    assert inside, seen  # cells done before the (only) block ended
    cells = [c for _, c, _, _ in seen]
    assert cells == sorted(cells) and cells[-1] == total
    order = [phase for i, (phase, *_) in enumerate(seen) if i == 0 or phase != seen[i - 1][0]]
    assert order == ["integrating", "labelling", "sealing", None], order  # None: every phase done
    etas = [eta for phase, c, blocks, eta in seen if phase == "integrating" and blocks == 0 and eta is not None]
    assert len(set(etas)) >= 2, seen  # it moves while the block works
    store = StudyStore(url)
    assert store.verify(deep=True).clean  # what the progress wrote is no damage
    (tmp_path / "s.zarr" / "live").mkdir(exist_ok=True)
    (tmp_path / "s.zarr" / "live" / "0.0.0").write_text('{"cells": 5}')  # a killed worker's leftover
    report = store.verify(deep=True)
    assert report.clean and not report.stray, report
    assert store.done_blocks() == {(0, 0, 0)}
