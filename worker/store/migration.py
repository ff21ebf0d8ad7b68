"""Store formats: `migrate` renames a store of an older format whose cells are computed as
now (schema.SAME_CELLS) to the current one, metadata only."""

from __future__ import annotations

import json
import warnings
from datetime import datetime, timezone

import numpy as np
import zarr

from pgtcore.vocabulary import STATE_COORDS

from api import views
from api.spec import StudySpec

from .files import _fs
from .schema import CELL_VARIABLES, FORMAT_VERSION, INDEX_COORDS, SAME_CELLS, code_version, variable_attrs, zarr_attrs
from .study_store import StudyStore


def migrate(url: str, storage_options: dict | None = None) -> int:
    """Rewrite a store of a format in SAME_CELLS (cells computed as now) to FORMAT_VERSION:
    metadata only (axis arrays renamed to the study's names, every array's dimension names
    and CF attributes, index coordinates, root attributes as NetCDF-storable text); the
    chunks and progress markers are not touched. Each step is idempotent, the format number
    is written last: a migration cut short is finished by running it again. Returns the
    format the store had."""
    store = StudyStore(url, storage_options)
    version = store.format_version()
    if version == FORMAT_VERSION:
        return version
    if version not in SAME_CELLS:
        raise ValueError(f"{url}: store format {version} holds cells classified by another method; it can be read "
                         "but not migrated: recompute the study")
    fs, path = _fs(url, storage_options)
    attrs = store.attrs()
    spec = StudySpec.model_validate(attrs["spec"])
    names = spec.dimension_names()
    for axis, name in names.items():  # the axis arrays scan, x, y under their names
        if axis != name and fs.exists(f"{path}/{axis}/zarr.json") and not fs.exists(f"{path}/{name}/zarr.json"):
            fs.mv(f"{path}/{axis}", f"{path}/{name}", recursive=True)
    for meta in fs.glob(f"{path}/*/zarr.json"):
        node = json.loads(fs.cat_file(meta))
        if node.get("node_type") != "array":
            continue
        variable = meta.rsplit("/", 2)[-2]
        node["dimension_names"] = [names.get(d, d) for d in node.get("dimension_names") or []]
        extra = variable_attrs(variable, node.get("attributes", {}).get("description", "")) \
            if variable in CELL_VARIABLES else {}
        if variable == "attractor_motion":
            extra = variable_attrs("motion", "motion class of the attractor")
        node["attributes"] = {**node.get("attributes", {}), **zarr_attrs(extra)}
        if variable in INDEX_COORDS:
            node["attributes"]["long_name"] = INDEX_COORDS[variable]
        with fs.open(meta, "w") as f:
            f.write(json.dumps(node, indent=2))
    root = store.group("r+")
    n = int(root["final_state"].shape[-1]) // 4
    sizes = {d: int(root[v].shape[i]) for d, v, i in (("record", "poincare", 3), ("multiplier", "multiplier_re", 3),
                                                       ("section", "sections", 3))}
    if "attractor_scan" in root:
        sizes.update({"attractor": int(root["attractor_scan"].shape[0]), "event": int(root["event_scan"].shape[0]),
                      "point": int(root["attractor_points"].shape[1])})
    for dim, size in sizes.items():
        if dim not in root:
            arr = root.create_array(dim, shape=(size,), chunks=(max(1, size),), dtype="i4", dimension_names=(dim,))
            if size:
                arr[:] = np.arange(size)
            arr.attrs["long_name"] = INDEX_COORDS[dim]
    if "state" not in root:
        labels = [f"{c}{i + 1}" for c in STATE_COORDS for i in range(n)]
        arr = root.create_array("state", shape=(len(labels),), chunks=(len(labels),), dtype=str,
                                dimension_names=("state",))
        arr[:] = np.array(labels)
    plain = {k: v for k, v in attrs.items() if not k.endswith("_json")}
    plain.update({"Conventions": "CF-1.10", "title": spec.name or f"pgt-study: {spec.scan.name} scan",
                  "history": f"{plain.get('history', '')}\n{datetime.now(timezone.utc).isoformat(timespec='seconds')} "
                             f"migrated from store format {version} by pgt-study {code_version()}".strip(),
                  views.VIEW_ATTR: 1, "dimensions_json": json.dumps(names)})
    plain.setdefault("source", f"pgt-study {plain.get('code_version', 'unknown')}")
    plain["pgt_study_format"] = version  # the number last (below)
    new = zarr_attrs(views.safe_attrs(plain))
    root.attrs.clear()
    root.attrs.update(new)
    root.attrs["pgt_study_format"] = FORMAT_VERSION
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        zarr.consolidate_metadata(store._mapper())
    return version
