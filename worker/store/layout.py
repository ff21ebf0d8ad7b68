"""Laying out a study's arrays: every cell variable chunked like the blocks, the coordinates
and the root attributes, all of them following from the spec (so a missing or damaged one is
laid out again from it)."""

from __future__ import annotations

import json
import warnings
from datetime import datetime, timezone

import numpy as np
import zarr
from zarr.codecs import BloscCodec

import pgtcore
from pgtcore.vocabulary import STATE_COORDS, stored_codes

from api import views
from api.spec import SCAN_POINT, StudySpec

from ..study import Study
from .files import _fs
from .schema import (CELL_DIMS, CELL_VARIABLES, FORMAT_VERSION, INDEX_COORDS, SECTION_FIELDS, _jsonable, code_version,
                     variable_attrs, zarr_attrs)


class StoreLayout:
    """The arrays a study's store is made of (a part of `StudyStore`)."""

    def _lay_out(self, study: Study) -> None:
        fs, path = _fs(self.url, self.storage_options)
        root = zarr.open_group(self._mapper(), mode="w", zarr_format=3)
        for name in CELL_VARIABLES:
            _create_cell_array(root, study, name)
        study.initial_values.create(root, _COMPRESSOR)
        _write_coordinates(root, study)
        root.attrs.update(root_attributes(study))
        with warnings.catch_warnings():  # consolidated metadata is a zarr-python extension for v3
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self._mapper())
        fs.makedirs(f"{path}/progress", exist_ok=True)

    def layout_names(self, study: Study) -> set[str]:
        """The arrays `create` lays out for `study`: every one must be there before a block runs."""
        names = set(CELL_VARIABLES) | coordinate_names(study)
        if study.spec.samples is not None:
            names.add("initial_state")
        return names

    def missing_layout(self, study: Study) -> list[str]:
        """The arrays of the layout that are not in the store (their metadata absent), sorted."""
        fs, path = _fs(self.url, self.storage_options)
        present = {p.rstrip("/").rsplit("/", 2)[-2] for p in fs.glob(f"{path}/*/zarr.json")}
        return sorted(self.layout_names(study) - present)

    def complete_layout(self, study: Study) -> list[str]:
        """Lay out again the arrays of the layout that are missing (what a creation cut short
        left out), without touching any array that is there; returns their names. Their
        chunks, if any survived, are kept: the metadata is the one `create` writes."""
        missing = self.missing_layout(study)
        if not missing:
            return []
        root = self.group("r+")
        for name in missing:
            if name in CELL_VARIABLES:
                _create_cell_array(root, study, name)
        if "initial_state" in missing:
            study.initial_values.create(root, _COMPRESSOR)
        if set(missing) & coordinate_names(study):
            _write_coordinates(root, study)  # all of them follow from the spec
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self._mapper())
        fs, path = _fs(self.url, self.storage_options)
        fs.makedirs(f"{path}/progress", exist_ok=True)
        return missing

    def rebuild_root(self, study: Study) -> None:
        """Write the root metadata again from the study's spec (the registry keeps it): the
        attributes `create` wrote, then the consolidated metadata of the arrays as they are."""
        fs, path = _fs(self.url, self.storage_options)
        meta = {"zarr_format": 3, "node_type": "group", "attributes": root_attributes(study)}
        fs.pipe_file(f"{path}/zarr.json", json.dumps(meta).encode())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=UserWarning)
            zarr.consolidate_metadata(self._mapper())

    def _restore(self, study: Study, keys: list[str]) -> None:
        """Lay out again what a repair removed and the spec determines: the coordinates, the
        label array's metadata (its values come back with the labelling), sampled states."""
        root = self.group("r+")
        names = {k.split("/", 1)[0] for k in keys}
        if names & coordinate_names(study):
            _write_coordinates(root, study)
        if "label/zarr.json" in keys:
            dtype, _, fill, doc = CELL_VARIABLES["label"]
            axis = study.spec.dimension_names()
            arr = root.create_array("label", shape=study.shape, chunks=study.chunks, dtype=dtype, fill_value=fill,
                                    compressors=BloscCodec(cname="zstd", clevel=5, shuffle="shuffle"),
                                    dimension_names=tuple(axis.get(d, d) for d in CELL_DIMS), overwrite=True)
            arr.attrs.update(zarr_attrs(variable_attrs("label", doc)))
        cx = study.chunks[1]
        for key in keys:
            parts = key.split("/")
            if parts[0] == "initial_state" and parts[1:2] == ["c"]:  # drawn from (seed, index): the same again
                start = int(parts[2]) * cx
                self.write_samples(start, study.initial_states(slice(start, start + cx), slice(0, 1)))


_COMPRESSOR = BloscCodec(cname="zstd", clevel=5, shuffle="shuffle")


def _create_cell_array(root: zarr.Group, study: Study, name: str) -> None:
    """One cell variable's array as `create` lays it out (chunked like the blocks)."""
    dtype, dims, fill, doc = CELL_VARIABLES[name]
    axis = study.spec.dimension_names()
    n = study.base.n_planets
    extra = {"record": study.spec.integration.n_record, "coord": len(study.spec.store.poincare_coords),
             "state": 4 * n, "mesh": 2 * n, "multiplier": 2 * n + 2, "section": pgtcore.MAX_SECTIONS,
             "section_field": len(SECTION_FIELDS), "box": 4}
    shape = study.shape + tuple(extra[d] for d in dims)
    chunks = study.chunks + tuple(extra[d] for d in dims)
    arr = root.create_array(name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill, compressors=_COMPRESSOR,
                            dimension_names=tuple(axis.get(a, a) for a in (*CELL_DIMS, *dims)))
    arr.attrs.update(zarr_attrs(variable_attrs(name, doc)))


def root_attributes(study: Study) -> dict:
    """The root group's attributes (as zarr stores them): what the store is (format, spec,
    model, code, CF conventions) and how to read its codes; also what `rebuild_root` writes
    back from a spec."""
    spec = study.spec
    return zarr_attrs(views.safe_attrs({
        "Conventions": "CF-1.10",
        "title": spec.name or f"pgt-study: {spec.scan.name} scan",
        "source": f"pgt-study {code_version()}",
        "history": f"{datetime.now(timezone.utc).isoformat(timespec='seconds')} created by pgt-study",
        "pgt_study_format": FORMAT_VERSION,
        views.VIEW_ATTR: 1,
        "dimensions_json": json.dumps(spec.dimension_names()),
        "spec": json.loads(spec.to_json()),
        "code_version": code_version(),
        "base_params": _jsonable(study.base.to_dict()),
        "model": "docs/model.md: Eq. (18) PGT, piecewise mesh forces, "
                 f"stiffness={study.base.stiffness}, temperature_effect={study.base.temperature_effect}",
        "motion_codes": stored_codes(pgtcore.Motion),
        "reason_codes": stored_codes(pgtcore.Reason),
        "fate_codes": stored_codes(pgtcore.Fate),
        "scan_targets": list(spec.scan.targets),
        "block_grid": list(study.block_grid),
        # a two-parameter map: the parameters along scan_point are coordinates to xarray (CF
        # `coordinates`), and the view's cube axes (api.views.named unstacks scan_point)
        **({} if spec.scan2 is None else {
            "coordinates": " ".join(a.name for a in spec.scan_axes),
            "scan2_targets": list(spec.scan2.targets),
            "scan_axes_json": json.dumps({"point": SCAN_POINT, "axes": [a.name for a in spec.scan_axes],
                                          "sizes": [len(a.array()) for a in spec.scan_axes]})}),
    }))


def _write_coordinates(root: zarr.Group, study: Study) -> None:
    """The coordinate arrays (scan, x, y under the study's names, the index coordinates and
    the label arrays of coord, mesh, section_field, state): all of them follow from the spec,
    so a damaged one is rewritten from it."""
    spec = study.spec
    axis = spec.dimension_names()
    n = study.base.n_planets
    xv, yv = spec.initial_axes()
    names = study.initial_values.axis_names()
    scan = (study.scan_values, spec.scan.name) if spec.scan2 is None else \
        (np.arange(study.shape[0], dtype=float), "point of the two-parameter scan (scan2-major)")
    coords = {"scan": (*scan, "dimensionless"), "x": (xv, *names[0]), "y": (yv, *names[1])}
    for dim, (values, long_name, units) in coords.items():
        arr = root.create_array(axis[dim], shape=values.shape, chunks=values.shape, dtype="f8",
                                dimension_names=(axis[dim],), overwrite=True)
        arr[:] = values
        arr.attrs.update({"long_name": long_name, "units": units})
    if spec.scan2 is not None:  # the parameters at every scan point: coordinates (root attr `coordinates`)
        for scan_axis, values in zip(spec.scan_axes, study.scan_points):
            arr = root.create_array(scan_axis.name, shape=values.shape, chunks=values.shape, dtype="f8",
                                    dimension_names=(axis["scan"],), overwrite=True)
            arr[:] = values
            arr.attrs.update({"long_name": scan_axis.name, "units": "dimensionless"})
    sizes = {"record": spec.integration.n_record, "multiplier": 2 * n + 2, "section": pgtcore.MAX_SECTIONS}
    for dim, size in sizes.items():
        arr = root.create_array(dim, shape=(size,), chunks=(size,), dtype="i4", dimension_names=(dim,),
                                overwrite=True)
        arr[:] = np.arange(size)
        arr.attrs["long_name"] = INDEX_COORDS[dim]
    for dim, labels in (("coord", spec.store.poincare_coords),
                        ("mesh", [f"s{i + 1}" for i in range(n)] + [f"r{i + 1}" for i in range(n)]),
                        ("section_field", list(SECTION_FIELDS)),
                        ("state", [f"{c}{i + 1}" for c in STATE_COORDS for i in range(n)])):
        arr = root.create_array(dim, shape=(len(labels),), chunks=(len(labels),), dtype=str,
                                dimension_names=(dim,), overwrite=True)
        arr[:] = np.array(labels)


def scan_coordinates(spec: StudySpec) -> set[str]:
    """A two-parameter map's parameter coordinates along its flattened scan (none otherwise)."""
    return set() if spec.scan2 is None else {a.name for a in spec.scan_axes}


def coordinate_names(study: Study) -> set[str]:
    """The arrays `_write_coordinates` writes."""
    return set(study.spec.dimension_names().values()) | scan_coordinates(study.spec) | {"record", "multiplier", "section", "coord", "mesh",
                                                          "section_field", "state"}
