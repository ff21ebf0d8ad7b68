"""Progress that tells, over real HTTP (uvicorn, its LocalCluster, SQLite, Zarr): a study of
one block shows cells done before the block ends, its phases in order with their own
progress, an ETA that moves while the block works, and the status listener says the same.
Counted, not timed: what the polls saw, whatever the machine's speed."""

from __future__ import annotations

import time

import httpx
import pytest

from procs import Service, free_port

# one block of 6 scan values x 64 cells, every cell its whole transient (fixed): 384 cells in
# slices of 41-64 cells (worker.run.blocks.slice_cells, settle_batch), each reported as it ends:
# 6 counts and 6 ETAs in 34 polls here (2026-12-25, AVX-512 host).
# The registry copy is written at most every 0.5 s (orchestrator.on_progress): with 3 slices
# (144 cells) a fast CI host ran the middle one in ~0.4 s and the polls saw one ETA only.
ONE_BLOCK = {"params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
             "scan": {"name": "omega", "values": [4.4, 4.35, 4.3, 4.25, 4.2, 4.15]},
             "grid": {"x": {"coord": "x_s", "num": 8}, "y": {"coord": "v_s", "num": 8}},
             "integration": {"method": "fixed", "n_transient": 900, "n_record": 16, "steps_per_period": 128},
             "store": {"chunk_scan": 6, "chunk_x": 8, "chunk_y": 8}}
CELLS = 6 * 8 * 8
WAITING = {"queued", "compiling kernels", "starting"}  # before the work: in whichever order they come
ORDER = ["integrating", "labelling", "sealing", "done"]


@pytest.mark.slow  # a service with its cluster (~1 min on 2 cores): `make test-slow`
def test_a_one_block_study_shows_cells_phases_and_a_moving_eta(tmp_path):
    env = {"PGT_WORKERS": "1", "PGT_LIVE_SECONDS": "0", "PGT_PROGRESS_SECONDS": "0",
           "PGT_STATUS_PORT": str(free_port())}
    svc = Service(tmp_path, env).start()
    try:
        with httpx.Client(base_url=svc.url, timeout=30) as http:
            sid = http.post("/studies", json={"spec": ONE_BLOCK}).json()["id"]
            seen = []
            for _ in range(3000):  # bounded: ~10 min at most
                st = http.get(f"/studies/{sid}").json()
                seen.append(st)
                if st["state"] in ("done", "failed", "cancelled"):
                    break
                time.sleep(0.1)
            assert st["state"] == "done", st
            inside = [s for s in seen if s["phase"] == "integrating" and s["progress"]["blocks_done"] == 0
                      and 0 < s["progress"]["cells_done"] < CELLS]
            assert inside, [s["progress"] for s in seen]
            assert all(s["progress"]["phase"]["unit"] == "cells" for s in inside)
            phases = [s["phase"] for i, s in enumerate(seen) if i == 0 or s["phase"] != seen[i - 1]["phase"]]
            work = [p for p in phases if p not in WAITING]
            assert phases[:len(phases) - len(work)] == [p for p in phases if p in WAITING], phases
            assert work == sorted(work, key=ORDER.index) and work[0] == "integrating" and work[-1] == "done", phases
            etas = {s["progress"]["eta_seconds"] for s in inside} - {None}
            assert len(etas) >= 2, [s["progress"] for s in inside]
            cells = [s["progress"]["cells_done"] for s in seen]
            assert cells == sorted(cells)
            final = st["progress"]["phases"]
            assert [p["name"] for p in final] == ["integrating", "labelling", "sealing"]
            assert all(p["state"] == "done" and p["done"] == p["total"] for p in final), final
            side = httpx.get(f"http://127.0.0.1:{env['PGT_STATUS_PORT']}/studies/{sid}", timeout=30).json()
            assert side == http.get(f"/studies/{sid}").json()
            assert http.post(f"/studies/{sid}/resume").status_code == 409  # verifies clean: live/ is no damage
    finally:
        svc.stop()
