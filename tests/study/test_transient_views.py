"""What the store says about transient chaos, and the views that draw a stored cell: a real
LocalCluster (worker processes) computes small studies into real Zarr stores."""

from __future__ import annotations

import numpy as np
import pytest
from distributed import Client, LocalCluster

import pgtcore
from pgtcore.survival import cells_escape_rate
from worker.run.campaign import run_study
from pgtcore.errors import FieldError
from worker import queries

SECT_4_2 = {  # where most cells wander before a periodic orbit captures them
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.08]},
    "grid": {"x": {"coord": "x_s", "num": 5}, "y": {"coord": "v_s", "num": 4}},
    "integration": {"transient_budget": 3000},
    "store": {"chunk_scan": 1, "chunk_x": 5, "chunk_y": 4},
}
CHAOTIC = {  # Table 1's chaotic window (Fig. 11d)
    "params": {"omega": 2.7},
    "scan": {"name": "eps", "values": [0.06]},
    "grid": {"x": {"coord": "x_s", "start": 0.9, "stop": 1.2, "num": 3},
             "y": {"coord": "v_s", "start": -0.05, "stop": 0.05, "num": 2}},
    "integration": {"transient_budget": 1000},
    "store": {"chunk_scan": 1, "chunk_x": 3, "chunk_y": 2},
}


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    root = tmp_path_factory.mktemp("transient")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        urls = {}
        for name, spec in (("sect42", SECT_4_2), ("chaotic", CHAOTIC)):
            urls[name] = str(root / f"{name}.zarr")
            run_study(urls[name], spec, client=client)
    return urls


def test_the_trajectory_shows_the_stored_class(stores):
    """For every cell: the class the view reports is the class stored; a periodic cell's
    drawn orbit closes on itself (P^p of the stored point, recomputed); the replayed
    transient ends bit for bit on the stored final state of a non-periodic cell and within
    the capture distance of a periodic cell's orbit."""
    seen = set()
    for url in stores.values():
        ds = queries.open_study(url)
        scan = ds.scan.values
        for k in range(ds.sizes["scan"]):
            for i, x in enumerate(ds.x.values):
                for j, y in enumerate(ds.y.values):
                    motion = int(ds.motion.values[k, i, j])
                    period = int(ds.period.values[k, i, j])
                    tr = queries.cell_trajectory(url, float(scan[k]), float(x), float(y), periods=4, transient=True)
                    assert tr["motion"] == queries.motion_name(motion, period)
                    assert tr["transient_periods"] == int(ds.transient_periods.values[k, i, j])
                    seen.add(tr["motion"])
                    if motion == pgtcore.Motion.UNBOUNDED:
                        continue
                    if motion == pgtcore.Motion.PERIODIC:
                        if period <= 4:
                            assert tr["closure"] < 1e-8
                        assert tr["replay_distance"] < 0.05
                        assert tr["capture"] == tr["transient_periods"]
                    else:
                        assert tr["replay_distance"] == 0.0
                        if motion == pgtcore.Motion.CHAOTIC:
                            assert tr["lyapunov_T"] > 3 * tr["lyapunov_T_err"]
    assert {"P1", "chaotic"} <= seen


def test_escape_rates_are_stored_and_agree_with_the_cells(stores):
    """The stored per-scan escape statistics are what the stored cells give (a view that
    recomputes agrees with the store); survival starts at 1 and never rises."""
    url = stores["sect42"]
    ds = queries.open_study(url)
    rates = queries.escape_rates(url)
    assert list(rates.omega) == [4.4, 4.08]
    for k in range(2):
        r = cells_escape_rate(ds.motion.values[k], ds.transient_periods.values[k], 256.0)
        assert rates.escapes[k] == r.escapes and rates.escape_exposure[k] == pytest.approx(r.exposure)
        if r.escapes:
            assert rates.escape_rate[k] == pytest.approx(r.kappa) and rates.escape_rate_err[k] == pytest.approx(r.err)
        assert rates.n_transient[k] == int((ds.reason.values[k] == pgtcore.Reason.TRANSIENT).sum())
    s = queries.survival(url)
    assert s.dims == ("omega", "survival_time") and (s.isel(survival_time=0) == 1).all()
    values = s.values
    assert (np.diff(values, axis=1)[np.isfinite(np.diff(values, axis=1))] <= 1e-12).all()
    whole = queries.dataset(url)  # the NetCDF export's view
    assert {"escape_rate", "escape_rate_err", "survival"} <= set(whole.data_vars)
    life = queries.lifetime_map(url, 4.08)
    assert life.dims == ("x_s1", "v_s1") and np.array_equal(life.values, ds.transient_periods.values[1])


def test_a_persistent_attractor_is_chaotic_with_a_bound(stores):
    url = stores["chaotic"]
    ds = queries.open_study(url)
    assert (ds.motion.values == pgtcore.Motion.CHAOTIC).all()
    rates = queries.escape_rates(url)
    assert rates.escapes[0] == 0 and rates.escape_rate_bound[0] == pytest.approx(
        -np.log(0.05) / (6 * (1000 - 256)))
    cat = queries.catalogue_table(url)
    assert ((cat.motion == pgtcore.Motion.CHAOTIC) & (cat.kind == "attractor")).any()
    assert not (cat.kind == "transient chaotic set").any()  # nothing escaped: no saddle


def test_the_catalogue_names_the_transient_chaotic_sets(stores):
    """A scan value whose cells escaped from chaos lists a transient chaotic set with its
    escape rate, apart from its attractors: one row per set past the predictability horizon
    (its cells' share, label -4, and the escapes its exit distribution rests on), or one row
    where cells escaped but none stayed past its horizon."""
    url = stores["sect42"]
    cat = queries.catalogue_table(url)
    rates = queries.escape_rates(url)
    saddles = cat[cat.kind == "transient chaotic set"]
    assert set(rates.omega[rates.escapes > 0]) <= set(saddles.omega)
    for _, row in saddles.iterrows():
        assert row.escape_rate == pytest.approx(float(rates.escape_rate[rates.omega == row.omega].iloc[0]), nan_ok=True)
    assert (saddles.label == pgtcore.TRANSIENT_LABEL).all()
    named = queries.dataset(url)
    for _, row in saddles[saddles.set >= 0].iterrows():
        labels = named.label.sel(omega=row.omega).values  # the catalogue gives the scan value, not the store's index
        assert row.fraction == pytest.approx(float((labels == pgtcore.TRANSIENT_LABEL).mean()))
    assert (cat[cat.kind == "attractor"].label >= 0).all()


def test_fates_past_the_horizon_are_stored_as_distributions(stores):
    """Every cell labelled -4 is past its horizon (fate followed or stopped) on a transient set;
    every followed one records where it went; the exit shares of each set sum to 1 over its
    escapes; the fractions as t -> infinity sum to 1 with the reserved classes."""
    url = stores["sect42"]
    ds = queries.open_study(url)
    transient = ds.label.values == pgtcore.TRANSIENT_LABEL
    assert np.isin(ds.fate.values[transient], (pgtcore.Fate.FOLLOWED, pgtcore.Fate.STOPPED)).all()
    followed = transient & (ds.fate.values == pgtcore.Fate.FOLLOWED)
    assert (ds.exit_label.values[followed] != -1).all() and (ds.exit_label.values[~followed] == -1).all()
    for s in queries.fate_sets(url):
        if s["escapes"]:
            assert sum(e["count"] for e in s["exits"]) == s["escapes"]
            assert sum(e["share"] for e in s["exits"]) == pytest.approx(1.0)
            assert all(e["low"] <= e["share"] <= e["high"] for e in s["exits"])
    stab = queries.basin_stability(url)
    for k in range(ds.sizes["scan"]):
        rows = stab[stab.scan_index == k]
        assert rows.fraction_asymptotic.fillna(0).sum() == pytest.approx(1.0)


def test_fractions_at_a_finite_time_go_from_the_stored_labels_to_the_asymptotic_ones(stores):
    """Each set's escape rate rests on its followed cells, at risk from their fate_entry; the
    fractions at time T sum to 1 with the share still on a transient; at T = 0 every
    past-horizon cell is on its set (the stored label -4's share), and at a T far beyond the
    sets' lifetimes the fractions are those as t -> infinity."""
    url = stores["sect42"]
    ds = queries.open_study(url)
    sets = [s for s in queries.fate_sets(url) if s["attractor"] == -1]
    assert sets and all(s["exposure"] > 0 for s in sets if s["followed"])
    for s in sets:
        if s["escapes"]:
            assert s["escape_rate"] > 0 and s["escape_rate_err"] > 0
            assert s["escape_rate"] == pytest.approx(-np.log1p(-s["escapes"] / s["exposure"]))
    stab = queries.basin_stability(url)
    lifetime = max(1.0 / s["escape_rate"] for s in sets if s["escapes"])
    for periods in (0.0, 1e3 * lifetime):
        at = queries.fractions_at(url, periods)
        for k in range(ds.sizes["scan"]):
            rows = at[at.scan_index == k]
            assert rows.fraction.sum() == pytest.approx(1.0)
            on_set = float(rows.fraction[rows.label == pgtcore.TRANSIENT_LABEL].iloc[0])
            if periods == 0.0:
                captured_later = ((ds.motion.values[k] == pgtcore.Motion.PERIODIC)
                                  & (ds.label.values[k] >= 0)).mean()  # every capture is after t = 0
                assert on_set == pytest.approx(float((ds.label.values[k] == pgtcore.TRANSIENT_LABEL).mean())
                                               + captured_later)
            elif all(s["escapes"] for s in sets if s["scan_index"] == k):
                assert on_set == pytest.approx(0.0, abs=1e-12)
                asym = stab[(stab.scan_index == k) & (stab.label >= 0)].set_index("label").fraction_asymptotic
                mine = rows[rows.label >= 0].set_index("label").fraction
                np.testing.assert_allclose(mine.reindex(asym.index).values, asym.values, atol=1e-12)
    with pytest.raises(FieldError, match="at_periods"):
        queries.fractions_at(url, -1.0)
