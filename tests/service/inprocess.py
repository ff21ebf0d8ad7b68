"""Finished studies for the service run in-process (starlette's TestClient): computed once
into a data root (SQLite registry, Zarr stores) by `run_study` on a thread-only Dask
cluster, their registry rows booked done as the orchestrator books them. Also the
requests of every query and figure route (json, netcdf, figures, their 404/409/422),
which tests/service/test_walks.py and a before/after byte check replay."""

from __future__ import annotations

import copy
import shutil
from datetime import datetime, timezone
from pathlib import Path

from helpers import SMALL_SPEC

GRID = copy.deepcopy(SMALL_SPEC)
SAMPLED = {"params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1}, "scan": {"name": "omega", "values": [4.14]},
           "samples": {"coords": ["x_s", "v_s"], "bounds": {"x_s": [-3, 3], "v_s": [-3, 3]}, "n": 16, "seed": 1},
           "integration": {"n_record": 16, "steps_per_period": 128}, "store": {"chunk_x": 8, "chunk_y": 1}}
MAP = {  # tests/service/test_map_http.py's two-parameter study with its continuation
    "name": "map in process",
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
FINISHED = datetime(2024, 1, 1, tzinfo=timezone.utc)


def settings_for(root: Path):
    from service.settings import Settings

    return Settings(data_root=root, database_url=f"sqlite:///{root / 'registry.db'}", scheduler=None, workers=1,
                    max_running=1, api_token=None)


def build(root: Path, specs: dict[str, dict]) -> dict[str, str]:
    """Studies computed into `root` (a fresh data root): name -> study id, done in the
    registry; the name "queued" (spec GRID) stays queued, with no store."""
    from distributed import Client, LocalCluster

    from service.registry import DONE, RUNNING, Registry
    from worker.run.campaign import run_study
    from worker.study import Study

    settings = settings_for(root)
    registry = Registry(settings.database_url)
    ids = {}
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        for name, spec in specs.items():
            study = Study.from_spec(spec)
            rec, _ = registry.create(study.spec.model_dump(), cells_total=study.spec.n_cells,
                                     blocks_total=len(study.blocks()))
            ids[name] = rec.id
            settings.store_path(rec.id).parent.mkdir(parents=True, exist_ok=True)
            progress = run_study(settings.store_location(rec.id), rec.spec, client=client)
            registry.transition(rec.id, RUNNING)
            registry.update(rec.id, cells_done=progress.cells_done, blocks_done=progress.blocks_done)
            registry.transition(rec.id, DONE, finished_at=FINISHED)
    study = Study.from_spec(GRID)
    rec, _ = registry.create(study.spec.model_dump(), cells_total=study.spec.n_cells, blocks_total=len(study.blocks()))
    ids["queued"] = rec.id
    registry.engine.dispose()
    return ids


def copy_root(built: Path, to: Path) -> Path:
    shutil.copytree(built, to)
    return to


def requests(ids: dict[str, str]) -> list[str]:
    """Paths (with queries) of every query and figure route in each format it offers, and
    their error answers: an unknown study (404), a study without results or with the wrong
    shape (409), values off the grid and unknown parameters (422)."""
    g, s, m, q = ids["grid"], ids["sampled"], ids["map"], ids["queued"]
    out = []
    for fmt in ("json", "netcdf", "png"):
        out += [f"/studies/{g}/basin?value=4.3&format={fmt}", f"/studies/{g}/bifurcation?format={fmt}",
                f"/studies/{g}/bifurcation?x=0.6&y=1&format={fmt}", f"/studies/{g}/escape-rates?format={fmt}",
                f"/studies/{g}/lifetime?value=4.3&format={fmt}", f"/studies/{m}/map?format={fmt}",
                f"/studies/{m}/map?view=coexistence&format={fmt}", f"/studies/{m}/orbit-continuation?format={fmt}"]
    for fmt in ("json", "png"):
        out += [f"/studies/{g}/fractions?format={fmt}", f"/studies/{s}/fractions?format={fmt}",
                f"/studies/{s}/samples?value=4.14&format={fmt}", f"/studies/{g}/dsr?format={fmt}",
                f"/studies/{g}/branches?format={fmt}", f"/studies/{g}/sections?format={fmt}",
                f"/studies/{g}/trajectory?scan=4.4&x=0&y=0&periods=2&format={fmt}",
                f"/studies/{g}/trajectory?scan=4.3&x=0.6&y=1&periods=2&transient=true&format={fmt}"]
    out += [f"/studies/{g}/basin?value=4.3&format=svg", f"/studies/{g}/basin?value=4.41&format=png&width=85mm&dpi=100",
            f"/studies/{m}/orbit-continuation?view=curves&format=png", f"/studies/{g}/samples?value=4.2",
            f"/studies/{g}/sections?section=1", f"/studies/{g}/bifurcation?coord=v_s1",
            f"/studies/{g}/basin-stability", f"/studies/{s}/basin-stability", f"/studies/{g}/fates",
            f"/studies/{g}/fates?at_periods=1000", f"/studies/{g}/attractors?value=4.4", f"/studies/{g}/events",
            f"/studies/{g}/events?basin_changes=true", f"/studies/{m}/bifurcation?format=json",
            f"/studies/{g}/trajectory?scan=4.4&x=0&y=0&periods=2&coord=v_s1&max_points=64"]
    # 404
    out += [f"/studies/nosuch/{p}" for p in ("basin?value=4.3", "basin?value=4.3&format=png", "fractions",
                                              "trajectory?scan=4.4&x=0&y=0", "trajectory?scan=4.4&x=0&y=0&format=png",
                                              "attractors?value=4.4", "events", "map", "escape-rates?format=netcdf")]
    # 409
    out += [f"/studies/{q}/{p}" for p in ("basin?value=4.3", "basin?value=4.3&format=png", "fractions",
                                           "trajectory?scan=4.4&x=0&y=0", "attractors?value=4.4", "dsr?format=png")]
    out += [f"/studies/{g}/map", f"/studies/{g}/map?format=png", f"/studies/{s}/basin?value=4.14",
            f"/studies/{s}/basin?value=4.14&format=png", f"/studies/{s}/lifetime?value=4.14",
            f"/studies/{m}/basin?value=0.02&value2=2.7", f"/studies/{m}/trajectory?scan=0.02&value2=2.75&x=1&y=0",
            f"/studies/{m}/basin?value=0.02&value2=2.75&format=png", f"/studies/{m}/fractions?value2=2.7&format=png",
            f"/studies/{m}/events", f"/studies/{m}/branches?value2=2.75"]
    # 422: a map's point without value2 or off its grid, value2 on a one-axis study
    out += [f"/studies/{m}/basin?value=0.02", f"/studies/{m}/basin?value=0.02&value2=9",
            f"/studies/{m}/fractions", f"/studies/{g}/fractions?value2=1"]
    # 422
    out += [f"/studies/{g}/basin?value=9", f"/studies/{g}/basin?value=9&format=png", f"/studies/{g}/basin",
            f"/studies/{g}/basin?value=nan", f"/studies/{g}/basin?valeu=4.3", f"/studies/{g}/trajectory?scan=9&x=0&y=0",
            f"/studies/{g}/trajectory?scan=4.4&x=50&y=0", f"/studies/{g}/trajectory?scan=9&x=0&y=0&format=png",
            f"/studies/{g}/trajectory?x=0&y=0", f"/studies/{g}/trajectory?scan=4.4&x=0&y=0&max_points=10**12",
            f"/studies/{g}/trajectory?scan=4.4&x=0&y=0&periods=4096&transient=true",
            f"/studies/{g}/lifetime?value=5", f"/studies/{g}/samples?value=9", f"/studies/{g}/attractors?value=9",
            f"/studies/{g}/bifurcation?coord=nope", f"/studies/{g}/bifurcation?x=50",
            f"/studies/{g}/orbit-continuation", f"/studies/{g}/orbit-continuation?format=png",
            f"/studies/{g}/basin?value=4.3&format=png&width=1mm", f"/studies/{g}/fractions?format=netcdf",
            f"/studies/{g}/sections?section=0", f"/studies/{g}/samples?value=4.3&coords=x_s1&format=png",
            f"/studies/{g}/map?format=png&x=50", f"/studies/{g}/fates?at_periods=-1"]
    return out
