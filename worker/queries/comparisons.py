"""Two or more studies side by side: basin fractions and bifurcation diagrams by response
class, the basin difference of two studies on one grid."""

from __future__ import annotations

import numpy as np
import xarray as xr

from api import views

from pgtcore.vocabulary import RESPONSE_OF_LABEL, name_of_response, response_code, response_rank

from .bifurcations import attractor_diagram
from .catalogues import catalogue
from .common import NotComputed, OutOfGrid, _study_of, nearest_index, open_study
from .maps import map_slice


# Labels and branches are numbered within one study; what two studies share is the response
# (P1, P2, chaotic, unbounded, ...): comparisons are by response class.

CHANGE_FLAGS = {0: "same", 1: "changed", -1: "not compared"}  # -1: a cell not computed in one of the two


UNLABELLED = 0  # the response code of a computed cell not matched to an attractor yet (no period is 0)


def _responses_at(ds: xr.Dataset, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The stored labels at scan index k and each cell's response code (pgtcore.vocabulary:
    period n, or the code of its class or reserved label) from the catalogue of that scan value."""
    labels = ds.label.isel(scan=k).values
    codes = {int(r["label"]): response_code(int(r["motion"]), int(r["period"]))
             for r in catalogue(ds, k).to_dict("records")}
    codes.update(RESPONSE_OF_LABEL)
    lookup = np.vectorize(lambda v: codes.get(int(v), UNLABELLED), otypes=[np.int64])
    return labels, lookup(labels) if labels.size else labels.astype(np.int64)


def _response_name(code: int) -> str:
    return "unlabelled" if code == UNLABELLED else name_of_response(code)


def _names(codes: np.ndarray) -> np.ndarray:
    return np.vectorize(_response_name, otypes=[object])(codes) if codes.size else codes.astype(object)


def on_slices(stores: dict[str, str | xr.Dataset], slices: dict[str, float]) -> dict[str, str | xr.Dataset]:
    """The studies as one-axis studies of their first parameter, what every comparison reads:
    a map (spec scan2) named in `slices` as its slice of fixed scan2 nearest its value there
    (map_slice), the others as they are. A map left out would be compared along its store's
    flattened scan index, which is no parameter: that is the caller's 422 at value2."""
    return {name: map_slice(s, slices[name]) if name in slices else s for name, s in stores.items()}


def compare_fractions(stores: dict[str, str | xr.Dataset]) -> xr.Dataset:
    """Basin fractions of each response class (P1, P2, chaotic, unbounded, undetermined, not
    computed) along the scan of every study (`stores`: name -> store), on the union of their
    scan values (NaN where a study has no such value): `fraction` (study, response, scan)."""
    opened = {name: open_study(s) for name, s in stores.items()}
    scan = np.unique(np.concatenate([ds.scan.values for ds in opened.values()]))
    per: dict[str, dict[int, np.ndarray]] = {}
    for name, ds in opened.items():
        table: dict[int, np.ndarray] = {}
        cells = np.maximum(_study_of(ds).initial_values.counted(ds.label.values.reshape(ds.sizes["scan"], -1))[0], 1)
        for k in range(ds.sizes["scan"]):
            at = int(np.searchsorted(scan, ds.scan.values[k]))
            _, responses = _responses_at(ds, k)
            kinds, counts = np.unique(responses.ravel(), return_counts=True)
            for kind, count in zip(kinds.tolist(), counts):
                table.setdefault(kind, np.where(np.isin(scan, ds.scan.values), 0.0, np.nan))[at] = count / cells[k]
        per[name] = table
    order = sorted({r for t in per.values() for r in t}, key=_response_order)
    values = np.full((len(per), len(order), len(scan)), np.nan)
    for i, name in enumerate(per):
        inside = np.isin(scan, opened[name].scan.values)
        for j, r in enumerate(order):
            values[i, j] = per[name].get(r, np.where(inside, 0.0, np.nan))
    scan_name = _scan_name(opened)
    return xr.Dataset({"fraction": (("study", "response", scan_name), values,
                                    {"long_name": "basin fraction of the response class"})},
                      coords={"study": list(per), "response": [_response_name(c) for c in order],
                              scan_name: (scan_name, scan, {"long_name": scan_name})})


def _response_order(code: int) -> tuple:
    """The periods by n, then the other classes in the vocabulary's order, unlabelled last."""
    return (2, 0) if code == UNLABELLED else response_rank(code)


def _scan_name(opened: dict[str, xr.Dataset]) -> str:
    names = {n: views.axis_names(ds).get("scan", "scan") for n, ds in opened.items()}
    if len(set(names.values())) > 1:
        raise OutOfGrid("studies", "the studies scan different parameters ("
                        + ", ".join(f"{n}: {v}" for n, v in names.items()) + "); a comparison needs one")
    return next(iter(names.values()))


def compare_bifurcation(stores: dict[str, str | xr.Dataset], coord: str = "x_s1") -> xr.Dataset:
    """Every catalogued attractor of every study at every scan value with its Poincare points
    of `coord`, one row a point (dim `point`): study, the scan value, the value, response,
    motion, period, basin fraction; what the compared bifurcation figure draws."""
    opened = {name: open_study(s) for name, s in stores.items()}
    scan_name = _scan_name(opened)
    cols: dict[str, list] = {k: [] for k in ("study", "scan", "value", "response", "motion", "period", "fraction")}
    from pgtcore.vocabulary import attractor_name

    for name, ds in opened.items():
        for a in attractor_diagram(ds, coord):
            p = np.asarray(a["points"], dtype=float)
            p = p[np.isfinite(p)]
            cols["study"] += [name] * len(p)
            cols["scan"] += [a["scan"]] * len(p)
            cols["value"] += p.tolist()
            cols["response"] += [attractor_name(a["motion"], a["period"])] * len(p)
            for k in ("motion", "period", "fraction"):
                cols[k] += [a[k]] * len(p)
    data = {k: ("point", np.asarray(v, dtype=object if k in ("study", "response") else None))
            for k, v in cols.items() if k != "scan"}
    data["fraction"] = ("point", np.asarray(cols["fraction"], dtype=float), {"long_name": "basin fraction of the "
                                                                                      "attractor"})
    data["value"] = ("point", np.asarray(cols["value"], dtype=float), {"long_name": f"{coord} at t = k T"})
    return xr.Dataset(data, coords={scan_name: ("point", np.asarray(cols["scan"], dtype=float))},
                      attrs={"coord": coord})


def same_grid(a: xr.Dataset, b: xr.Dataset) -> str | None:
    """Why two studies' basin maps are not on one grid (None: they are)."""
    na, nb = views.axis_names(a), views.axis_names(b)
    for axis in ("x", "y"):
        if na.get(axis) != nb.get(axis):
            return f"grid {axis}: {na.get(axis)} against {nb.get(axis)}"
        va, vb = a[axis].values, b[axis].values
        if va.shape != vb.shape or not np.allclose(va, vb, rtol=1e-9, atol=1e-12):
            return (f"grid {axis} ({na.get(axis)}): {len(va)} values in [{va.min():g}, {va.max():g}] against "
                    f"{len(vb)} in [{vb.min():g}, {vb.max():g}]")
    return None


def basin_difference(store_a: str | xr.Dataset, store_b: str | xr.Dataset, value: float,
                     names: tuple[str, str] = ("a", "b")) -> xr.Dataset:
    """Which cells of one grid reach a different response (attractor class and period) in
    study b than in study a at the scan value `value` (present in both): the stored labels
    and responses of each and `change` (0 same, 1 changed, -1 a cell not computed in one).
    Raises OutOfGrid at "studies" for different grids or scan parameters, at "value" for a
    value either study lacks; NotComputed where either has nothing at that value."""
    a, b = open_study(store_a), open_study(store_b)
    _scan_name({names[0]: a, names[1]: b})
    why = same_grid(a, b)
    if why is not None:
        raise OutOfGrid("studies", f"{names[0]} and {names[1]} are not on one grid ({why}); a basin difference "
                        "needs the same initial values")
    ka, kb = nearest_index(a.scan.values, value, "value"), nearest_index(b.scan.values, value, "value")
    sa, sb = float(a.scan.values[ka]), float(b.scan.values[kb])
    if not np.isclose(sa, sb, rtol=1e-9, atol=1e-12):
        raise OutOfGrid("value", f"{names[0]} has {sa:g} and {names[1]} {sb:g} nearest {value:g}; a basin difference "
                        "needs one scan value both studies computed")
    for ds, k, n in ((a, ka, names[0]), (b, kb, names[1])):
        if (ds.label.isel(scan=k).values == -1).all():
            raise NotComputed(f"{n}: no cell at scan value {sa:g} is labelled yet")
    la, ra = _responses_at(a, ka)
    lb, rb = _responses_at(b, kb)
    change = np.where((la == -1) | (lb == -1), -1, (ra != rb).astype(np.int8)).astype(np.int8)
    ra, rb = _names(ra), _names(rb)
    axes = views.axis_names(a)
    dims = (axes.get("x", "x"), axes.get("y", "y"))
    coords = {dims[0]: (dims[0], a.x.values, dict(a.x.attrs)), dims[1]: (dims[1], a.y.values, dict(a.y.attrs)),
              axes.get("scan", "scan"): sa}
    ds = xr.Dataset({f"label_{names[0]}": (dims, la, {"long_name": f"attractor label in {names[0]} (its own "
                                                                  "numbering)"}),
                     f"label_{names[1]}": (dims, lb, {"long_name": f"attractor label in {names[1]}"}),
                     f"response_{names[0]}": (dims, ra.astype(str), {"long_name": f"response in {names[0]}"}),
                     f"response_{names[1]}": (dims, rb.astype(str), {"long_name": f"response in {names[1]}"}),
                     "change": (dims, change, {"long_name": f"response in {names[1]} against {names[0]}",
                                               **views.flags(CHANGE_FLAGS)})},
                    coords=coords, attrs={"studies": f"{names[0]},{names[1]}",
                                          "changed_fraction": float((change == 1).mean())})
    for c in ds.coords.values():
        c.attrs = views.safe_attrs(c.attrs)
    return ds
