"""Basin stability by sampling: deterministic draws in any state subspace, the
kinematic constraint, the binomial standard error (coverage over many seeds, not one lucky
draw), the target-error stopping rule, and the campaign on a real LocalCluster: stopping per
scan value, determinism across worker counts, a killed client resumed without redrawing."""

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
from distributed import Client, LocalCluster
from pydantic import ValidationError

import pgtcore
from api.spec import load_spec
from worker.run.campaign import run_study
from worker import queries
from worker.study import sampling
from worker.run.postprocess import sample_counts
from worker.store import StudyStore
from worker.study import SpecError, Study

ROOT = Path(__file__).resolve().parents[2]
BOX = {"x_s": [-3.0, 3.0], "v_s": [-3.0, 3.0]}


def smp(**kw) -> dict:
    base = {"sampler": "uniform", "coords": ["x_s", "v_s"], "bounds": BOX, "n": 300, "seed": 7, "round_size": 64}
    return {**base, **kw}


def study(samples: dict, **kw) -> Study:
    return Study.from_spec({"scan": {"name": "omega", "values": [4.4]}, "samples": samples,
                            "store": {"chunk_x": 16}, **kw})


# -- draws ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("sampler", ["uniform", "gaussian", "sobol", "lhs"])
def test_sample_i_depends_on_seed_and_i_only_and_every_state_is_on_the_constraint(sampler):
    # planet 1's ring deflection sampled (its sun deflection is then the partner the
    # projection moves), the other planets' sun deflections, every planet's v_s independently
    coords = ["x_s2", "x_s3", "v_s", "x_r1"]
    spec = smp(sampler=sampler, planets="independent", coords=coords,
               bounds={"x_s2": [-3.0, 3.0], "x_s3": [-3.0, 3.0], "v_s": [-3.0, 3.0], "x_r1": [-1.0, 1.0]})
    if sampler == "gaussian":
        spec = {**spec, "bounds": None, "mean": {"x_s2": 0.5, "x_s3": 0.5, "v_s": 0.5, "x_r1": 0.0},
                "std": {"x_s2": 1.0, "x_s3": 1.0, "v_s": 1.0, "x_r1": 0.3}}
    s = study(spec)
    whole = s.initial_states(slice(0, 300), slice(0, 1))
    # any split, any order, any block alone: the same states (a resume or another worker
    # regenerates exactly the samples it needs)
    parts = np.concatenate([s.initial_states(slice(a, b), slice(0, 1)) for a, b in ((0, 64), (64, 100), (100, 257), (257, 300))])
    np.testing.assert_array_equal(parts, whole)
    np.testing.assert_array_equal(s.initial_states(slice(137, 250), slice(0, 1)), whole[137:250])
    pgtcore.check_states(s.base, whole)  # raises on a violated constraint
    other = study({**spec, "seed": 8}).initial_states(slice(0, 300), slice(0, 1))
    assert not np.allclose(other, whole)
    # independent planets: three different v_s values per state; the sampled coordinates kept
    # as drawn (their partners, x_s1 and the ring deflections of planets 2 and 3, move)
    assert (np.ptp(whole[:, 3:6], axis=1) > 0).all()
    drawn = sampling.raw_states(s.spec.samples, 3, 0, 300)
    np.testing.assert_array_equal(whole[:, [1, 2, 3, 4, 5, 6]], drawn[:, [1, 2, 3, 4, 5, 6]])
    if sampler != "gaussian":
        assert (whole[:, 6] >= -1).all() and (whole[:, 6] <= 1).all()
        assert whole[:, 1:6].min() >= -3 and whole[:, 1:6].max() <= 3
        # marginally uniform: the mean of 1500 U(-3, 3) within 4 standard errors (sd sqrt(3))
        assert abs(whole[:, 1:6].mean()) < 4 * np.sqrt(3) / np.sqrt(1500)
    else:
        assert abs(whole[:, 1:6].mean() - 0.5) < 4 / np.sqrt(1500)


def test_planets_alike_need_no_projection_and_a_table_is_taken_as_given():
    s = study(smp())
    y = s.initial_states(slice(0, 50), slice(0, 1))
    raw = sampling.raw_states(s.spec.samples, 3, 0, 50)
    np.testing.assert_array_equal(y, raw)  # already on the constraint: bit for bit
    assert (y[:, 0:3] == y[:, [0]]).all() and (y[:, 6:] == 0).all()
    rows = [[0.5, -1.0], [2.0, 0.25]]
    t = study({"sampler": "table", "coords": ["x_s", "v_s"], "rows": rows})
    assert t.shape == (1, 2, 1)
    np.testing.assert_array_equal(t.initial_states(slice(0, 2), slice(0, 1))[:, [0, 3]], rows)


def test_the_projection_moves_only_the_partner_coordinates_by_the_least_change():
    n = 3
    y = np.zeros((4, 4 * n))
    y[:, 0:3] = np.random.default_rng(0).normal(size=(4, 3))  # x_s per planet, x_r = 0
    y[:, 10] = 1.5  # v_r2 sampled: its partner is v_s2
    p = sampling.project(y, n, sampled={0, 1, 2, 10})
    pgtcore.check_states(pgtcore.Params(), p)
    np.testing.assert_array_equal(p[:, 0:3], y[:, 0:3])  # sampled sun coordinates kept
    assert (p[:, 10] == 1.5).all()  # ... and the sampled ring velocity
    np.testing.assert_allclose(p[:, 6:9].mean(axis=1), 0, atol=1e-15)  # ring mean kept (least squares)
    np.testing.assert_allclose(p[:, 4], 0.5 - 1.5)  # v_s2 = c - v_r2, c = mean of the sums = 1.5 / 3
    np.testing.assert_allclose(p[:, [9, 11]], 0.5)  # v_r1, v_r3 = c - 0


def test_bad_samples_are_422_material_naming_the_field():
    def loc_of(samples: dict, **kw) -> tuple:
        with pytest.raises(ValidationError) as err:
            load_spec({"scan": {"values": [4.4]}, "samples": samples, **kw})
        return err.value.errors()[0]["loc"]

    assert loc_of(smp(bounds=None)) == ("samples", "bounds")
    assert loc_of(smp(coords=["x_s", "x_s1"], bounds={"x_s": [0, 1], "x_s1": [0, 1]})) == ("samples", "coords")
    assert loc_of(smp(bounds={"x_s": [1, 0], "v_s": [0, 1]})) == ("samples", "bounds")
    assert loc_of(smp(n=None, target_error=0.01)) == ("samples", "max_samples")
    assert loc_of(smp(sampler="sobol", round_size=48)) == ("samples", "round_size")
    assert loc_of(smp(round_size=24)) == ("samples", "round_size")  # not whole blocks of chunk_x 16
    with pytest.raises(ValidationError) as err:
        load_spec({"scan": {"values": [4.4]}})
    assert err.value.errors()[0]["loc"] == ("grid",)
    with pytest.raises(ValidationError) as err:
        load_spec({"scan": {"values": [4.4]}, "samples": smp(),
                   "grid": {"x": {"coord": "x_s"}, "y": {"coord": "v_s"}}})
    assert err.value.errors()[0]["loc"] == ("samples",)
    with pytest.raises(SpecError) as err:
        study(smp(coords=["x_s4"], bounds={"x_s4": [0, 1]}))
    assert err.value.field == "samples.coords"
    with pytest.raises(SpecError) as err:  # the symmetric subspace needs every planet alike
        study(smp(coords=["x_s1", "v_s"], bounds={"x_s1": [0, 1], "v_s": [0, 1]}),
              integration={"subspace": "symmetric"})
    assert err.value.field == "integration.subspace"
    # a table row off the constraint is refused, never changed: x_s1 alone moves planet 1
    with pytest.raises(SpecError) as err:
        study({"sampler": "table", "coords": ["x_s", "v_s"], "rows": [[0.0, 0.0], [1.0, 0.0]],
               "fixed": {"x_r1": 0.5}})
    assert err.value.field == "samples.rows[0]"


# -- statistics: the reported error covers the truth as often as it says ------------------------
def synthetic_labels(y: np.ndarray) -> np.ndarray:
    """A labelling with known basin fractions on the box (-3, 3)^2 of (x_s1, v_s1): a disc of
    radius 1.5 (pi 1.5^2 / 36 = 0.19635), the half plane x > 1 outside it (1/3 minus the
    disc's part beyond x = 1), the rest."""
    x, v = y[:, 0], y[:, 3]
    disc = x**2 + v**2 < 1.5**2
    return np.where(disc, 0, np.where(x > 1, 1, 2))


def true_fractions() -> np.ndarray:
    r, a = 1.5, 1.0
    segment = r**2 * np.arccos(a / r) - a * np.sqrt(r**2 - a**2)  # the disc's part beyond x = a
    disc = np.pi * r**2 / 36
    right = (2 * 6 - segment) / 36
    return np.array([disc, right, 1 - disc - right])


def coverage_limits(p: float, trials: int) -> tuple[float, float]:
    """3-sigma binomial limits of an observed coverage rate (the seeds are fixed, so the test
    is deterministic; the limits say the rate is what it claims, not a lucky value). The
    three fractions of one draw are dependent (they sum to 1): `trials` counts draws, not
    fractions, which widens the limits (the mean of 3 x 200 dependent indicators varies at
    most like that of 200 independent ones)."""
    sd = np.sqrt(p * (1 - p) / trials)
    return p - 3 * sd, p + 3 * sd


@pytest.mark.parametrize("sampler", ["uniform", "lhs", "sobol"])
def test_the_standard_error_covers_the_true_fraction_at_its_nominal_rate(sampler):
    truth = true_fractions()
    seeds, n = 200, 512  # a power of 2: Sobol' points balanced
    inside = {1: [], 2: []}
    for seed in range(seeds):
        s = study(smp(sampler=sampler, seed=seed, n=n, round_size=512))
        counts = np.bincount(synthetic_labels(s.initial_states(slice(0, n), slice(0, 1))), minlength=3)
        frac, err = counts / n, sampling.fraction_error(counts, n)
        for z in inside:
            inside[z].append(np.abs(frac - truth) <= z * err)
    one, two = np.mean(inside[1]), np.mean(inside[2])
    if sampler == "uniform":  # random sampling: the binomial error is the error
        lo, hi = coverage_limits(0.6827, seeds)
        assert lo <= one <= hi, one
        lo, hi = coverage_limits(0.9545, seeds)
        assert lo <= two <= hi, two
    else:  # stratified / low-discrepancy: the binomial error overstates, the intervals cover at least as often
        assert one >= coverage_limits(0.6827, seeds)[0], one
        assert two >= coverage_limits(0.9545, seeds)[0], two


def test_the_target_error_rule_stops_below_the_target_and_keeps_coverage():
    """The campaign's rule (worker.study.sampling.stop_reason on the largest error of a scan value)
    applied round by round to the synthetic labelling: it stops at the first look whose
    every fraction's error is below the target, or at the budget; stopping on an estimated
    error (optional stopping) still covers at the nominal rate within binomial limits."""
    truth = true_fractions()
    target, rounds, budget = 0.02, 64, 4096
    hits, sizes = [], []
    for seed in range(200):
        s = study(smp(seed=seed, n=None, target_error=target, max_samples=budget, round_size=rounds))
        labels = np.zeros(0, int)
        while True:
            labels = np.concatenate([labels, synthetic_labels(s.initial_states(slice(len(labels), len(labels) + rounds), slice(0, 1)))])
            counts = np.bincount(labels, minlength=3)
            reason = sampling.stop_reason(sampling.largest_error(counts, len(labels)), len(labels), target, budget)
            if reason:
                break
        err = sampling.fraction_error(counts, len(labels))
        assert reason == "target" and err.max() < target
        previous = np.bincount(labels[:-rounds], minlength=3)
        assert sampling.largest_error(previous, len(labels) - rounds) >= target  # the first look below it
        hits.append(np.abs(counts / len(labels) - truth) <= 2 * err)
        sizes.append(len(labels))
    lo, hi = coverage_limits(0.9545, 200)
    assert lo <= np.mean(hits) <= hi, np.mean(hits)
    # N follows the worst fraction: S (1 - S) / target^2 for S = 0.45 is 619
    assert 560 <= np.median(sizes) <= 704, np.median(sizes)
    assert sampling.stop_reason(0.5, budget, target, budget) == "budget"
    assert sampling.stop_reason(0.5, budget - 1, target, budget) is None


# -- the campaign on a real cluster ---------------------------------------------------------------
# Under the default model 4.4 has one attractor (every sample on P1: error 0 after one round,
# stops by target); at 4.05 P1 and chaotic sets split the box about 2:1 (31 P1 of 48 draws,
# pgtcore.evaluate on an AVX2 host), so the error stays above 0.05 up to the budget of 48.
# Which attractor a sample reaches after its chaotic transient depends on the host's last bits
# (numpy's vector width changes the mesh tables by an ulp): Fig. 17's 4.14, split ~4:1, had its
# first 16 draws all on P1 on an AVX2 host, and stopped by target there
SAMPLED = {
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.05]},
    "samples": {"sampler": "uniform", "coords": ["x_s", "v_s"], "bounds": BOX, "seed": 1,
                "target_error": 0.05, "max_samples": 48, "round_size": 16},
    "integration": {"n_record": 16, "steps_per_period": 128},
    "store": {"chunk_scan": 1, "chunk_x": 8, "chunk_y": 1},
}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The study computed once, uninterrupted, on 2 worker processes."""
    url = str(tmp_path_factory.mktemp("bs") / "reference.zarr")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as c:
        run_study(url, SAMPLED, client=c)
    return url


def test_each_scan_value_stops_by_its_own_rule_and_fractions_are_over_its_samples(reference):
    ds = queries.open_study(reference)
    s = Study.from_spec(SAMPLED)
    smp_ = s.spec.samples
    assert list(ds.sample_stop.values) == ["target", "budget"]
    n = ds.n_computed.values
    assert list(n) == [16, 48]
    for k in range(2):
        counts, computed = sample_counts(reference, k, int(n[k]))
        assert computed == n[k]
        err = sampling.largest_error(np.array(counts), int(n[k]))
        if ds.sample_stop.values[k] == "target":
            assert err < smp_.target_error
        else:
            assert err >= smp_.target_error and n[k] == smp_.max_samples
        if n[k] > smp_.round_size:  # every earlier look was above the target
            for m in range(smp_.round_size, int(n[k]), smp_.round_size):
                c, _ = sample_counts(reference, k, m)
                assert sampling.largest_error(np.array(c), m) >= smp_.target_error
    labels = ds.label.values[:, :, 0]
    assert (labels[0, 16:] == -1).all() and (labels[0, :16] != -1).all() and (labels[1] != -1).all()
    # the stored states are the deterministic draws; the fractions are over N, not the capacity
    np.testing.assert_array_equal(ds.initial_state.values, s.initial_states(slice(0, 48), slice(0, 1)))
    table = queries.basin_stability(ds)
    for k in range(2):
        rows = table[table.scan_index == k]
        assert rows.fraction.sum() == pytest.approx(1.0)
        assert (rows.n == n[k]).all()
        np.testing.assert_allclose(rows.fraction_err, np.sqrt(rows.fraction * (1 - rows.fraction) / n[k]))
    assert set(table.stop) == {"target", "budget"}
    assert len(table[table.scan_index == 1]) >= 2  # coexisting responses at 4.05
    f = queries.fractions(ds)
    assert list(f["n"]) == [16, 48] and -1 not in f["reserved"]
    # the chaotic share at 4.05 is a reserved class over its own 48 samples, not an attractor
    reserved = table[(table.scan_index == 1) & (table.label < 0)]
    assert len(reserved) == 1 and reserved.fraction.iloc[0] == pytest.approx((labels[1] < 0).sum() / 48)
    # events on samples: a source basin's share is over the 16 samples computed at both values,
    # a new response's over the 48 of its own value. At 4.05 the draws may reach no second
    # periodic attractor (none on an AVX2 host: no event); at Fig. 17's 4.14 a period-3 one did
    ev = queries.events(ds, include_basin_changes=True)
    assert (ev.fraction <= 1).all()
    per = np.where(ev.kind == "new", 48, 16)
    np.testing.assert_allclose(ev.basin_share * per, np.round(ev.basin_share * per), atol=1e-9)
    one = queries.sampled_states(ds, 4.05, ["x_s1", "v_s1"], label=0)
    assert len(one) == int((labels[1] == 0).sum()) and (one.label == 0).all()
    np.testing.assert_array_equal(one[["x_s1", "v_s1"]].to_numpy(), ds.initial_state.values[one["sample"], :][:, [0, 3]])


def test_the_same_spec_gives_the_same_study_on_one_worker(reference, tmp_path):
    url = str(tmp_path / "one.zarr")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as c:
        run_study(url, SAMPLED, client=c)
    a, b = queries.open_study(reference), queries.open_study(url)
    for name in ("initial_state", "poincare", "label", "period", "n_computed", "attractor_fraction",
                 "attractor_fraction_err", "sample_stop"):
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def _pgt(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "service.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)


@pytest.mark.slow
def test_a_killed_client_resumes_by_adding_rounds_and_never_redraws(reference, tmp_path):
    spec_file = tmp_path / "sampled.json"
    spec_file.write_text(json.dumps(SAMPLED))
    url = str(tmp_path / "killed.zarr")
    store = StudyStore(url)
    proc = _pgt("run", str(spec_file), "--store", url, "--workers", "2")
    deadline = time.time() + 240
    while time.time() < deadline:  # kill once the second round is drawn and assigned
        if int(store.sampling_state().get("assigned", {}).get("1", 0)) >= 32:
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the client, its cluster and workers
    proc.wait()
    state = store.sampling_state()
    assert 32 <= state["drawn"] < 48 or len(store.done_blocks()) < 8, state  # killed before the end
    drawn = int(state["drawn"])
    before = queries.open_study(url).initial_state.values[:drawn].copy()
    marked = {b: os.path.getmtime(store._marker(b)) for b in store.done_blocks()}
    resumed = _pgt("run", "--resume", "--store", url, "--workers", "2")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err.decode()
    ds, ref = queries.open_study(url), queries.open_study(reference)
    np.testing.assert_array_equal(ds.initial_state.values[:drawn], before)  # never redrawn
    assert all(os.path.getmtime(store._marker(b)) == t for b, t in marked.items())  # nothing recomputed
    for name in ("initial_state", "poincare", "label", "n_computed", "attractor_fraction", "sample_stop"):
        np.testing.assert_array_equal(ds[name].values, ref[name].values, err_msg=name)
