"""Two-parameter maps (spec `scan2`): the spec's checks at the field at fault, and a real
omega x eps study through Dask worker processes checked cell by cell against the one-axis
studies of its slices (fixed eps): the physics check that the cube is assembled right."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import xarray as xr
from dask.distributed import Client, LocalCluster
from pydantic import ValidationError

from api.spec import load_spec
from worker import queries
from worker.run.campaign import run_study
from worker.study import SpecError, Study

OMEGA = [4.4, 4.2, 3.0, 2.2]
EPS = [0.05, 0.1, 0.14]
MAP = {
    "params": {"F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": OMEGA},
    "scan2": {"name": "eps", "values": EPS},
    # two initial values: near the equilibrium and a large sun-mesh deflection
    "grid": {"x": {"coord": "x_s", "start": 0.0, "stop": 2.5, "num": 2}, "y": {"coord": "v_s", "start": 0.0,
                                                                                  "stop": 0.0, "num": 1}},
    "integration": {"n_transient": 60, "transient_budget": 800, "probe_start": 128, "n_record": 16,
                    "steps_per_period": 128},
    "store": {"chunk_scan": 3, "chunk_x": 2, "chunk_y": 1},  # chunks cross slices: blocks are not per slice
}


def _errors(spec: dict) -> list[tuple]:
    with pytest.raises(ValidationError) as err:
        load_spec(spec)
    return [tuple(e["loc"]) for e in err.value.errors()]


def test_second_scan_axis_is_validated_at_its_field():
    spec = copy.deepcopy(MAP)
    s = load_spec(spec)
    assert s.shape == (12, 2, 1) and s.n_cells == 24
    first, second = s.scan_points()
    assert first.tolist() == OMEGA * 3 and second.tolist() == [e for e in EPS for _ in OMEGA]  # scan2-major
    same = copy.deepcopy(MAP) | {"scan2": {"name": "omega", "values": [1.0, 2.0]}}
    assert ("scan2", "name") in _errors(same)
    alias = copy.deepcopy(MAP) | {"scan": {"name": "eps1", "values": [0.1]}, "scan2": {"name": "eps", "values": [0.2]}}
    assert ("scan2", "name") in _errors(alias)  # eps sets eps1 and eps2: the first scan's parameter
    fixed = copy.deepcopy(MAP)
    fixed["params"]["eps2"] = 0.1
    assert ("params", "eps2") in _errors(fixed)
    big = copy.deepcopy(MAP) | {"max_cells": 23}
    with pytest.raises(ValidationError, match=r"24 cells \(4 x 3 scan values x 2 x 1\)"):
        load_spec(big)
    continuation = copy.deepcopy(MAP) | {"mode": "continuation"}
    assert ("mode",) in _errors(continuation)
    sampled = {k: v for k, v in copy.deepcopy(MAP).items() if k != "grid"}
    sampled["samples"] = {"coords": ["x_s"], "bounds": {"x_s": [-1, 1]}, "n": 16, "round_size": 16}
    sampled["store"] = {"chunk_x": 16}
    assert ("scan2",) in _errors(sampled)
    # the model's own ranges, at the scan2 value at fault
    negative = copy.deepcopy(MAP) | {"scan2": {"name": "eps", "values": [0.1, -0.5]}}
    with pytest.raises(SpecError) as err:
        Study.from_spec(negative)
    assert err.value.field == "scan2.values[1]"
    unknown = copy.deepcopy(MAP) | {"scan2": {"name": "epsilon", "values": [0.1]}}
    with pytest.raises(SpecError) as err:
        Study.from_spec(unknown)
    assert err.value.field == "scan2.name" and "eps" in err.value.message


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def studies(client, tmp_path_factory):
    """The map and the one-axis studies of its slices, each run through the workers."""
    root = tmp_path_factory.mktemp("maps")
    url = str(root / "map.zarr")
    run_study(url, MAP, client=client)
    slices = []
    for j, eps in enumerate(EPS):
        one = {k: copy.deepcopy(v) for k, v in MAP.items() if k != "scan2"}
        one["params"].update({"eps1": eps, "eps2": eps})
        one_url = str(root / f"eps{j}.zarr")
        run_study(one_url, one, client=client)
        slices.append(one_url)
    return url, slices


CELLS = ("motion", "period", "reason", "label", "dsr", "dir", "bdir", "lyapunov", "transient_periods")


@pytest.mark.slow  # four studies through the workers: ~50 s on this machine
def test_map_agrees_cell_by_cell_with_the_one_axis_studies_of_its_slices(studies, tmp_path):
    url, slices = studies
    ds = xr.open_zarr(url)  # the store as it is, in the study's names
    assert ds.motion.dims == ("scan_point", "x_s1", "v_s1")
    assert ds["omega"].dims == ("scan_point",) and "eps" in ds.coords
    cube = queries.dataset(url)  # the view: one cube
    assert cube.motion.dims == ("eps", "omega", "x_s1", "v_s1")
    assert cube.eps.values.tolist() == EPS and cube.omega.values.tolist() == OMEGA
    classes = set()
    for j, one_url in enumerate(slices):
        one = queries.dataset(one_url)
        for name in CELLS:
            got, want = cube[name].isel(eps=j).values, one[name].values
            assert np.array_equal(got, want, equal_nan=True), (name, EPS[j])
        classes |= set(np.unique(one.motion.values).tolist())
        # the catalogue per scan value and the events along the slice, as the one-axis study has them
        flat_index = cube.attractor_scan.values
        for k in range(len(OMEGA)):
            mine = (flat_index == j * len(OMEGA) + k)
            theirs = one.attractor_scan.values == k
            for column in ("attractor_label", "attractor_motion", "attractor_period", "attractor_fraction",
                           "attractor_dsr"):
                assert np.array_equal(cube[column].values[mine], one[column].values[theirs], equal_nan=True), column
        events = (cube.event_scan.values // len(OMEGA)) == j
        assert cube.event_kind.values[events].tolist() == one.event_kind.values.tolist()
        assert (cube.event_scan.values[events] % len(OMEGA)).tolist() == one.event_scan.values.tolist()
        assert np.array_equal(cube.n_attractors.isel(eps=j).values, one.n_attractors.values)
    assert len(classes) >= 2, f"the map should hold more than one motion class, got {classes}"
    # branch and response ids stay unique across slices (each slice numbered on)
    per_slice = [set(cube.attractor_branch.values[cube.attractor_scan.values // len(OMEGA) == j]) for j in range(3)]
    assert all(not (a & b) for i, a in enumerate(per_slice) for b in per_slice[i + 1:])
    cube.load().to_netcdf(tmp_path / "map.nc")  # the view is NetCDF-storable as it is
    with xr.open_dataset(tmp_path / "map.nc") as nc:
        assert nc.motion.dims == ("eps", "omega", "x_s1", "v_s1")
    back = queries.open_study(cube)  # the queries take the view back to the store's axes
    assert back.motion.dims == ("scan", "x", "y")
    assert np.array_equal(back.motion.values, queries.open_study(url).motion.values)


@pytest.mark.slow  # the studies of the test above (module fixture)
def test_map_figure_draws_each_class_where_the_store_holds_it(studies):
    """The response figure's pixel at the centre of every (omega, eps) cell of every
    initial value's panel has the colour of the class the store holds there."""
    import figures
    from service import render

    url, _ = studies
    m = queries.parameter_map(url)
    panels = render.map_panels(m, "response")
    assert len(panels) == 2  # one per initial value
    fig, axes = figures.draw_map("response", m.omega.values, m.eps.values, panels, "omega", "eps", "",
                                 figures.Output("png", 100, title=False))
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3]
    height = image.shape[0]
    seen = set()
    for p, panel in enumerate(panels):
        ax = axes[0][p]
        for j, eps in enumerate(m.eps.values):
            for i, omega in enumerate(m.omega.values):
                code = int(m.response.values[j, i, p, 0])
                assert panel.values[j, i] == code
                px, py = ax.transData.transform((omega, eps))
                rgb = tuple(int(v) for v in image[int(round(height - py)), int(round(px))])
                want = tuple(int(round(255 * c)) for c in figures.to_rgb(figures.response_class_color(code)))
                assert max(abs(a - b) for a, b in zip(rgb, want)) <= 1, (omega, eps, p, code, rgb, want)
                seen.add(code)
    assert len(seen) >= 2
    figures.plt.close(fig)
