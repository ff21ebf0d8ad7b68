"""Run the reproduction's studies through the campaign engine, resumably: a finished store
is reused, an interrupted one resumed, a store whose spec no longer matches its file redone."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

from api.spec import load_spec
from worker.store import StudyStore
from worker.study import Study

from worker.run.campaign import connect, run_study
from .experiments import EXPERIMENTS, Experiment

Say = Callable[[str], None]


def store_path(data: Path, level: str, experiment: str, variant: str) -> Path:
    return data / level / f"{experiment}--{variant}.zarr"


def _finished(store: StudyStore, study: Study) -> bool:
    return len(store.done_blocks()) == len(study.blocks()) and "attractor_scan" in store.group("r")


def studies(level: str, only: set[str] | None = None, variants: set[str] | None = None) -> list[tuple[Experiment, str]]:
    return [(e, v) for e in EXPERIMENTS if not only or e.key in only for v in e.variants_at(level) if not variants or v in variants]


def run_all(level: str, data: Path, *, workers: int | None = None, only: set[str] | None = None,
            variants: set[str] | None = None, say: Say = print) -> dict[tuple[str, str], Path]:
    """Compute every study of `level` (or of the experiments in `only`) into `data`; returns
    (experiment, variant) -> store. Wall times per study go to `timings.json` beside them."""
    todo = studies(level, only, variants)
    (data / level).mkdir(parents=True, exist_ok=True)
    timings_file = data / level / "timings.json"
    timings = json.loads(timings_file.read_text()) if timings_file.exists() else {}
    paths: dict[tuple[str, str], Path] = {}
    with connect(None, workers) as client:
        for n, (experiment, variant) in enumerate(todo, 1):
            spec = load_spec(experiment.spec(level, variant))
            study = Study.from_spec(spec)
            path = store_path(data, level, experiment.key, variant)
            paths[(experiment.key, variant)] = path
            store = StudyStore(str(path))
            resume = False
            if store.exists():
                if store.spec().to_json() != spec.to_json():
                    say(f"[{n}/{len(todo)}] {path.name}: its spec file changed, recomputing")
                    store.delete()
                elif _finished(store, study):
                    say(f"[{n}/{len(todo)}] {path.name}: done before ({timings.get(path.name, {}).get('seconds', '?')} s)")
                    continue
                else:
                    resume = True
            say(f"[{n}/{len(todo)}] {path.name}: {spec.n_cells} cells" + (" (resuming)" if resume else ""))
            started = time.perf_counter()
            if resume:
                run_study(str(path), resume=True, client=client)
            else:
                run_study(str(path), spec, client=client)
            seconds = time.perf_counter() - started
            previous = timings.get(path.name, {}).get("seconds", 0.0) if resume else 0.0
            timings[path.name] = {"seconds": round(previous + seconds, 1), "cells": spec.n_cells,
                                  "workers": len(client.nthreads())}
            timings_file.write_text(json.dumps(timings, indent=1, sort_keys=True))
            say(f"    {seconds:.0f} s")
    return paths
