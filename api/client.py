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

    def open(self, study_id: str) -> xr.Dataset:
        """The study's store, opened lazily over HTTP."""
        options = {"headers": {"Authorization": f"Bearer {self._token}"}} if self._token else {}
        return xr.open_zarr(f"{self.url}/studies/{study_id}/zarr", storage_options=options)
