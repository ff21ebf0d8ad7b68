"""The Python client of the REST service; returns xarray objects. Speaks HTTP only."""

from __future__ import annotations

import sys
import time
from typing import Any

import httpx
import numpy as np
import xarray as xr


class ServiceError(RuntimeError):
    def __init__(self, status: int, detail: Any) -> None:
        super().__init__(f"HTTP {status}: {detail}")
        self.status, self.detail = status, detail


class Client:
    def __init__(self, url: str, token: str | None = None, timeout: float = 60.0) -> None:
        self.url = url.rstrip("/")
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout)
        self._token = token

    def _call(self, method: str, path: str, **kw) -> Any:
        r = self._http.request(method, path, **kw)
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail")
            except ValueError:
                detail = r.text
            raise ServiceError(r.status_code, detail)
        return r.json() if r.content else None

    def submit(self, spec: dict, priority: int = 0, key: str | None = None) -> str:
        headers = {"Idempotency-Key": key} if key else {}
        return self._call("POST", "/studies", json={"spec": spec, "priority": priority}, headers=headers)["id"]

    def status(self, study_id: str) -> dict:
        return self._call("GET", f"/studies/{study_id}")

    def cancel(self, study_id: str) -> dict:
        return self._call("POST", f"/studies/{study_id}/cancel")

    def wait(self, study_id: str, timeout: float | None = None, poll: float = 0.5, progress: bool = True) -> dict:
        started = time.monotonic()
        while True:
            st = self.status(study_id)
            if progress:
                p = st["progress"]
                eta = p["eta_seconds"]
                sys.stderr.write(f"\r{st['state']:>9} {p['fraction']:6.1%} {p['cells_done']}/{p['cells_total']} cells"
                                 f" ETA {'--' if eta is None else f'{eta:.0f} s'}   ")
            if st["state"] in ("done", "failed", "cancelled"):
                if progress:
                    sys.stderr.write("\n")
                return st
            if timeout is not None and time.monotonic() - started > timeout:
                raise TimeoutError(f"study {study_id} still {st['state']} after {timeout} s")
            time.sleep(poll)

    def basin(self, study_id: str, value: float) -> xr.DataArray:
        b = self._call("GET", f"/studies/{study_id}/basin", params={"value": value})
        return xr.DataArray(np.array(b["labels"]), dims=("x", "y"), coords={"x": b["x"], "y": b["y"], "scan": b["scan"]},
                            name="label", attrs={"catalogue": b["catalogue"]})

    def bifurcation(self, study_id: str, coord: str = "x_s1", x: float | None = None, y: float | None = None) -> xr.DataArray:
        params = {"coord": coord, **({"x": x} if x is not None else {}), **({"y": y} if y is not None else {})}
        b = self._call("GET", f"/studies/{study_id}/bifurcation", params=params)
        pts = np.array(b["points"], dtype=float)
        return xr.DataArray(pts, dims=b["dims"], coords={"scan": b["scan"]}, name=coord)

    def fractions(self, study_id: str) -> xr.Dataset:
        """Basin fraction of every branch along the scan with its standard error and N:
        variables `fraction` and `fraction_err` (branch, scan), `n` (scan)."""
        f = self._call("GET", f"/studies/{study_id}/fractions")
        names = list(f["branches"]) + list(f["reserved"])
        value = [f["branches"][b] for b in f["branches"]] + [f["reserved"][r] for r in f["reserved"]]
        errors = [f.get("branches_err", {}).get(b) for b in f["branches"]] + \
                 [f.get("reserved_err", {}).get(r) for r in f["reserved"]]
        nan = [np.nan] * len(f["scan"])
        as_float = lambda rows: np.array([[np.nan if v is None else v for v in (r or nan)] for r in rows],  # noqa: E731
                                         dtype=float).reshape(len(rows), len(f["scan"]))
        return xr.Dataset({"fraction": (("branch", "scan"), as_float(value)),
                           "fraction_err": (("branch", "scan"), as_float(errors)),
                           "n": (("scan",), np.array(f.get("n") or nan, dtype=float))},
                          coords={"branch": names, "scan": f["scan"]}, attrs={"scan_name": f["scan_name"]})

    def basin_stability(self, study_id: str) -> list[dict]:
        """Per scan value and attractor: fraction, fraction_err (sqrt(S (1 - S) / N)), n, and
        for a sampled study why it stopped (n, target, budget). Rows for pandas.DataFrame."""
        return self._call("GET", f"/studies/{study_id}/basin-stability")["rows"]

    def samples(self, study_id: str, value: float, coords: list[str] | None = None, label: int | None = None,
                branch: int | None = None) -> dict[str, np.ndarray]:
        """The initial states at the scan value nearest `value` (all, or one attractor's or
        branch's), as columns: sample, label, branch and the requested state coordinates."""
        params: dict[str, Any] = {"value": value}
        if coords:
            params["coords"] = ",".join(coords)
        if label is not None:
            params["label"] = label
        if branch is not None:
            params["branch"] = branch
        r = self._call("GET", f"/studies/{study_id}/samples", params=params)
        rows = np.array(r["rows"], dtype=float).reshape(-1, len(r["columns"]))
        out = {c: rows[:, i] for i, c in enumerate(r["columns"])}
        for c in ("sample", "label", "branch"):
            out[c] = out[c].astype(int)
        return out

    def open(self, study_id: str) -> xr.Dataset:
        """The study's store, opened lazily over HTTP."""
        options = {"headers": {"Authorization": f"Bearer {self._token}"}} if self._token else {}
        return xr.open_zarr(f"{self.url}/studies/{study_id}/zarr", storage_options=options)
