"""The Python client of the REST service; returns xarray and pandas objects. Speaks HTTP only.

```python
from api.client import Client
c = Client("http://127.0.0.1:8000")          # or Client() with PGT_URL / PGT_PORT, PGT_API_TOKEN
sid = c.submit(spec)                          # a dict, or load_spec("examples/first_study.yaml")
c.wait(sid)                                   # progress bar (tqdm.auto: text or notebook widget)
c.basin(sid, 4.4)                             # DataArray (x_s1, v_s1), the study's own names and units
c.bifurcation(sid)                            # DataArray (omega, x_s1, v_s1, record)
c.open(sid)                                   # the whole study, lazily over HTTP (the same view)
c.export(sid)                                 # the whole study loaded from a NetCDF download
c.plot(sid, "basin", value=4.4, path="basin.png")
c.compare([sid, other], "basin", value=4.4)   # which cells changed response between two studies
```

Transient failures are retried with bounded exponential backoff: connection errors, 502,
503 and 504, and 429 (after its Retry-After). A 4xx answer is never retried: it will not
change. A POST is retried only where repeating it is harmless: `submit` always sends an
Idempotency-Key (one is made up if none is given), so the service creates one study
whatever the number of tries; other POSTs are retried only when they did not reach the
service (connect errors) or were refused unprocessed (429).
"""

from __future__ import annotations

import builtins  # `list` is also a method of Client: annotations name the builtin
import io
import os
import sys
import time
import uuid
from pathlib import Path
from typing import Any, Callable

import httpx
import numpy as np
import pandas as pd
import xarray as xr

from . import views

RETRY_STATUS = {502, 503, 504}
FIGURES = ("basin", "bifurcation", "fractions", "dsr", "branches", "sections", "trajectory", "samples",
           "escape-rates", "lifetime", "map")
FINAL_STATES = ("done", "failed", "cancelled")


class ServiceError(RuntimeError):
    """An answer of the service that is not a success: `status` and its `detail`."""

    def __init__(self, status: int, detail: Any) -> None:
        super().__init__(f"HTTP {status}: {_describe(detail)}")
        self.status, self.detail = status, detail


def _describe(detail: Any) -> str:
    """FastAPI's list of field errors as `field: message; ...`, anything else as it is."""
    if isinstance(detail, list) and detail and all(isinstance(e, dict) and "msg" in e for e in detail):
        return "; ".join(f"{'.'.join(str(p) for p in e.get('loc', ()) if p not in ('body', 'query'))}: {e['msg']}"
                         for e in detail[:5])
    return str(detail)


def token_is_sendable(token: str) -> bool:
    """Whether a bearer token can be sent in an Authorization header as it is (no line
    break, space or control character: a token read from a file often ends in a newline)."""
    return bool(token) and token.isprintable() and not any(c.isspace() for c in token)


def default_url() -> str:
    """PGT_URL, else the local service on PGT_PORT (default 8000)."""
    return os.environ.get("PGT_URL") or f"http://127.0.0.1:{os.environ.get('PGT_PORT', '8000')}"


class Client:
    """A session with one service. `retries`: tries after the first on transient failures;
    `backoff`: the first wait in seconds, doubled each time up to `max_backoff`."""

    def __init__(self, url: str | None = None, token: str | None = None, timeout: float = 60.0, retries: int = 5,
                 backoff: float = 0.5, max_backoff: float = 10.0) -> None:
        self.url = (url or default_url()).rstrip("/")
        self._token = token if token is not None else os.environ.get("PGT_API_TOKEN") or None
        if self._token is not None and not token_is_sendable(self._token):
            # no header can carry it: every request would fail as if the service were away
            raise ValueError("token: it contains a line break, a space or a control character (check "
                             "--token / PGT_API_TOKEN)")
        headers = {"Authorization": f"Bearer {self._token}"} if self._token else {}
        self._http = httpx.Client(base_url=self.url, headers=headers, timeout=timeout)
        self.retries, self.backoff, self.max_backoff = retries, backoff, max_backoff
        self.retried = 0  # transient failures ridden out so far (for logs and tests)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- transport --------------------------------------------------------------------------
    def delay(self, attempt: int, retry_after: str | None = None) -> float:
        """Seconds before try `attempt` + 1: the server's Retry-After if it gave one (bounded
        by max_backoff), else backoff * 2^attempt, at most max_backoff."""
        if retry_after is not None:
            try:
                return min(max(float(retry_after), 0.0), self.max_backoff)
            except ValueError:
                pass  # an HTTP date: fall back to our own schedule
        return min(self.backoff * 2 ** attempt, self.max_backoff)

    def _send(self, method: str, path: str, idempotent: bool | None = None, **kw: Any) -> httpx.Response:
        idempotent = method in ("GET", "HEAD", "DELETE", "PUT") if idempotent is None else idempotent
        attempt = 0
        while True:
            try:
                r = self._http.request(method, path, **kw)
            except (httpx.ConnectError, httpx.ConnectTimeout) as err:
                # never reached the service: harmless to repeat whatever the method
                if attempt >= self.retries:
                    raise ConnectionError(f"{self.url}: service unreachable ({type(err).__name__}) "
                                          f"after {attempt + 1} tries") from err
                wait = self.delay(attempt)
            except httpx.TransportError:
                if not idempotent or attempt >= self.retries:
                    raise
                wait = self.delay(attempt)
            else:
                transient = r.status_code == 429 or r.status_code in RETRY_STATUS and idempotent
                if not transient or attempt >= self.retries:
                    return r
                wait = self.delay(attempt, r.headers.get("Retry-After"))
            attempt += 1
            self.retried += 1
            time.sleep(wait)

    def _call(self, method: str, path: str, idempotent: bool | None = None, **kw: Any) -> Any:
        return _json(self._checked(method, path, idempotent, **kw))

    def _checked(self, method: str, path: str, idempotent: bool | None = None, **kw: Any) -> httpx.Response:
        r = self._send(method, path, idempotent, **kw)
        if r.status_code >= 400:
            try:
                detail = r.json().get("detail")
            except ValueError:
                detail = r.text
            raise ServiceError(r.status_code, detail)
        return r

    # -- lifecycle ----------------------------------------------------------------------------
    def submit(self, spec: dict | Any, priority: int = 0, key: str | None = None) -> str:
        """Submit a study (a dict or an api.spec.StudySpec); returns its id. The same `key`
        again returns the same study (with the same spec; another spec is a 409)."""
        if hasattr(spec, "model_dump"):
            spec = spec.model_dump(exclude_none=True)
        headers = {"Idempotency-Key": key or f"client-{uuid.uuid4()}"}
        return self._call("POST", "/studies", idempotent=True, json={"spec": spec, "priority": priority},
                          headers=headers)["id"]

    def submit_text(self, text: str, priority: int = 0, key: str | None = None) -> str:
        """Submit a study given as YAML or JSON text (as in a study file)."""
        headers = {"Idempotency-Key": key or f"client-{uuid.uuid4()}", "Content-Type": "text/plain"}
        return self._call("POST", "/studies/text", idempotent=True, params={"priority": priority},
                          content=text.encode(), headers=headers)["id"]

    def list(self, state: str | None = None, offset: int = 0, limit: int = 50) -> list[dict]:
        """Studies, newest first (each as `status` describes it)."""
        params = {"offset": offset, "limit": limit, **({"state": state} if state else {})}
        return self._call("GET", "/studies", params=params)["items"]

    def status(self, study_id: str) -> dict:
        return self._call("GET", f"/studies/{study_id}")

    def axes(self, study_id: str) -> dict[str, np.ndarray]:
        """The study's scan axes in order, name -> values: one, or two for a map (spec scan2),
        whose points the other methods take as (value, value2)."""
        st = self.status(study_id)
        return {a["name"]: _floats(a["values"]) for a in st.get("axes") or
                [{"name": st["scan_name"], "values": st.get("scan_values") or []}]}

    def cancel(self, study_id: str) -> dict:
        return self._call("POST", f"/studies/{study_id}/cancel")

    def resume(self, study_id: str) -> dict:
        return self._call("POST", f"/studies/{study_id}/resume")

    def delete(self, study_id: str) -> None:
        self._call("DELETE", f"/studies/{study_id}")

    def wait(self, study_id: str, timeout: float | None = None, poll: float = 0.5, progress: bool = True) -> dict:
        """Poll until the study is done, failed or cancelled; returns its last status. With
        `progress`, a bar of cells (tqdm.auto: a widget in notebooks, text elsewhere; a plain
        line on stderr without tqdm)."""
        started = time.monotonic()
        bar = _Progress(study_id) if progress else None
        try:
            while True:
                st = self.status(study_id)
                if bar:
                    bar.update(st)
                if st["state"] in FINAL_STATES:
                    return st
                if timeout is not None and time.monotonic() - started > timeout:
                    raise TimeoutError(f"study {study_id} still {st['state']} after {timeout} s")
                time.sleep(poll)
        finally:
            if bar:
                bar.close()

    # -- results as data ------------------------------------------------------------------------
    def basin(self, study_id: str, value: float, value2: float | None = None) -> xr.DataArray:
        """Attractor labels over the initial values at the scan value nearest `value`: the
        service's selection of the study's dataset (dims e.g. x_s1, v_s1; the scan value
        as a scalar coordinate named after the scanned parameter; units as stored), with
        `attrs["catalogue_json"]` (see `attractors` for it as a table). A map (spec scan2):
        the point (value, value2), the scan2 value a scalar coordinate too."""
        return self._netcdf(f"/studies/{study_id}/basin", {"value": value, "format": "netcdf",
                                                            **_at2(value2)})["label"]

    def bifurcation(self, study_id: str, coord: str = "x_s1", x: float | None = None,
                    y: float | None = None, value2: float | None = None) -> xr.DataArray:
        """Poincare points of `coord` along the scan: dims (scan parameter, grid axes, record),
        or (scan parameter, record) for the initial value nearest (x, y)."""
        params = {"coord": coord, "format": "netcdf", **({"x": x} if x is not None else {}),
                  **({"y": y} if y is not None else {}), **_at2(value2)}
        return self._netcdf(f"/studies/{study_id}/bifurcation", params)["poincare"]

    def dsr(self, study_id: str, value2: float | None = None) -> xr.Dataset:
        """DSR, DIR and BDIR of mesh s1 per branch along the scan (dims branch, scan
        parameter) and their means over all computed initial values."""
        r = self._call("GET", f"/studies/{study_id}/dsr", params=_at2(value2))
        scan = r["scan_name"]
        branches = sorted({int(b) for c in r["rates"].values() for b in c})
        data: dict[str, Any] = {}
        for name, curves in r["rates"].items():
            table = np.full((len(branches), len(r["scan"])), np.nan)
            for i, b in enumerate(branches):
                if str(b) in curves:
                    table[i] = _floats(curves[str(b)])
            data[name] = (("branch", scan), table, {"long_name": f"{name.upper()} of mesh s1, mean over the branch"})
            data[f"mean_{name}"] = ((scan,), _floats(r["mean"][name]),
                                    {"long_name": f"{name.upper()} of mesh s1, mean over all initial values"})
        return xr.Dataset(data, coords={"branch": branches, scan: (scan, _floats(r["scan"]), {"long_name": scan})})

    def attractors(self, study_id: str, value: float, value2: float | None = None) -> pd.DataFrame:
        """The attractor catalogue at the scan value nearest `value` (a map: the point (value,
        value2)), one row per attractor."""
        r = self._call("GET", f"/studies/{study_id}/attractors", params={"value": value, **_at2(value2)})
        frame = pd.DataFrame(r["attractors"])
        frame.attrs["scan"] = r["scan"]
        return frame

    def events(self, study_id: str, basin_changes: bool = False, value2: float | None = None) -> pd.DataFrame:
        """Bifurcation events along the scan; basin changes between persisting attractors on
        request. A map: every slice's (columns scan and scan2), or the slice at `value2`."""
        r = self._call("GET", f"/studies/{study_id}/events", params={"basin_changes": str(basin_changes).lower(),
                                                                      **_at2(value2)})
        return pd.DataFrame(r["events"])

    def orbit_continuation(self, study_id: str) -> xr.Dataset:
        """The study's continued branches (along `point`, with `point_branch`), bifurcations
        (along `bifurcation`; `bifurcation_kind` indexes attrs["kinds"]) and two-parameter curve
        points (along `curve_point`), as stored (spec orbit_continuation)."""
        return self._netcdf(f"/studies/{study_id}/orbit-continuation", {"format": "netcdf"})

    def trajectory(self, study_id: str, scan: float, x: float, y: float, periods: int = 8,
                   transient: bool = False, coord: str = "x_s1",
                   max_points: int | None = None, value2: float | None = None) -> xr.Dataset:
        """One stored cell over `periods` forcing periods on its stored attractor (drawn from
        its stored final state): every state coordinate over `t` (x_s1 .. v_rN), its Poincare
        points (`poincare_<coord>` over `point`), the amplitude spectrum of `coord`
        (`spectrum` over `frequency`, in units of the mesh frequency: harmonics at 1, 2, ...);
        attrs: the stored class and its evidence (motion, period, reason, spectral radius and
        residual, or lambda T +- its error over record_periods ending at transient_periods).
        `transient`: also x_s1, v_s1 at every t = k T from t = 0 (transient_x_s1 /
        transient_v_s1 over `period`), replayed for exactly the stored transient, with
        `capture` and `replay_distance`. At most `max_points` samples come (default: the
        service's PGT_MAX_TRAJECTORY_POINTS): every `stride`-th of `points_integrated` (attrs;
        `transient_stride` for the replay). A map (spec scan2): the cell at (scan, value2)."""
        params: dict = {"value": scan, "x": x, "y": y, "periods": periods, "coord": coord,
                        "transient": str(bool(transient)).lower(), **_at2(value2)}
        if max_points is not None:
            params["max_points"] = max_points
        r = self._call("GET", f"/studies/{study_id}/trajectory", params=params)
        states = r.get("states") or {"x_s1": r["x_s1"], "v_s1": r["v_s1"]}
        data: dict[str, Any] = {c: ("t", _floats(v), {"long_name": f"{c} on the stored attractor"})
                                for c, v in states.items()}
        data.update({f"poincare_{c}": ("point", _floats(v)) for c, v in r["poincare"].items()})
        coords: dict[str, Any] = {"t": ("t", _floats(r["t"]), {"long_name": "time t = w_n tau",
                                                              "units": "1/w_n"})}
        if r.get("spectrum"):
            data["spectrum"] = ("frequency", _floats(r["spectrum"]["amplitude"]),
                                {"long_name": f"amplitude spectrum of {r['spectrum']['coord']} (Hann window)"})
            coords["frequency"] = ("frequency", _floats(r["spectrum"]["frequency"]),
                                   {"long_name": "frequency / mesh frequency", "units": "f_mesh"})
        if r.get("transient") is not None:
            data["transient_x_s1"] = ("period", _floats(r["transient"]["x_s1"]))
            data["transient_v_s1"] = ("period", _floats(r["transient"]["v_s1"]))
            coords["period"] = ("period", np.asarray(r["transient"]["period"], dtype=int),
                                {"long_name": "period k of t = k T"})
        ds = xr.Dataset(data, coords=coords)
        keep = ("scan", "value2", "x", "y", "omega", "period", "motion", "reason", "label", "transient_periods",
                "record_periods", "lyapunov_T", "lyapunov_T_err", "spectral_radius", "residual", "closure", "capture",
                "replay_distance", "stride", "points_integrated")
        ds.attrs = views.safe_attrs({k: r[k] for k in keep if r.get(k) is not None})
        if r.get("transient") is not None and r["transient"].get("stride") is not None:
            ds.attrs["transient_stride"] = r["transient"]["stride"]
        return ds

    def escape_rates(self, study_id: str, value2: float | None = None) -> pd.DataFrame:
        """Per scan value, the escape rate kappa (1/period) of the cells from the chaotic set
        with its standard error, or the 95 % bound without an escape; escapes, cell-periods,
        cells left chaotic transients, the mean lifetime. A map: the slice at `value2`."""
        r = self._call("GET", f"/studies/{study_id}/escape-rates", params=_at2(value2))
        return pd.DataFrame(r["rows"], columns=r["columns"])

    def fates(self, study_id: str) -> pd.DataFrame:
        """Where the chaotic sets' escapes lead, one row per (set, destination): the scan
        value, the set's past-horizon cells and escapes, the destination's label and name,
        its count, share and 95 % Wilson interval (low, high). Cells past their
        predictability horizon (label -4) have their set's distribution as their fate."""
        r = self._call("GET", f"/studies/{study_id}/fates")
        rows = [{"set": s["set"], "scan_index": s["scan_index"], r["scan_name"]: s["scan"], "set_cells": s["cells"],
                 "followed": s["followed"], "escapes": s["escapes"], "censored": s["censored"], **e}
                for s in r["sets"] for e in s["exits"]]
        return pd.DataFrame(rows, columns=["set", "scan_index", r["scan_name"], "set_cells", "followed", "escapes",
                                           "censored", "label", "name", "count", "share", "low", "high"])

    def fractions_at(self, study_id: str, periods: float) -> pd.DataFrame:
        """Basin fractions at a finite time of `periods` periods (what a brute force run that
        long would find), with standard errors, one row per scan value and destination; label
        -4 is the share still on a chaotic transient then. The cells past their predictability
        horizon enter through their sets' escape rates and exit distributions."""
        r = self._call("GET", f"/studies/{study_id}/fates", params={"at_periods": periods})
        frame = pd.DataFrame(r["fractions_at"], columns=["scan_index", "scan", "label", "name", "fraction",
                                                         "fraction_err"])
        return frame.rename(columns={"scan": r["scan_name"]})

    def survival(self, study_id: str, value2: float | None = None) -> xr.DataArray:
        """The stored survival curves S(t): share of each scan value's cells not yet captured
        (a map: of the slice at `value2`)."""
        r = self._call("GET", f"/studies/{study_id}/escape-rates", params=_at2(value2))
        rates = pd.DataFrame(r["rows"], columns=r["columns"])
        name = r["scan_name"]
        return xr.DataArray(np.asarray(r["survival"], dtype=float).reshape(len(rates), -1),
                            dims=(name, "survival_time"),
                            coords={name: rates[name].to_numpy(dtype=float),
                                    "survival_time": ("survival_time", _floats(r["survival_time"]),
                                                      {"units": "period"})},
                            name="survival")

    def lifetime(self, study_id: str, value: float, value2: float | None = None) -> xr.DataArray:
        """Transient-lifetime map at one scan value: periods before capture (or integrated, for
        cells never captured: attrs `captured`, a boolean mask)."""
        r = self._call("GET", f"/studies/{study_id}/lifetime", params={"value": value, **_at2(value2)})
        da = xr.DataArray(np.asarray(r["transient_periods"], dtype=float), dims=(r["x_name"], r["y_name"]),
                          coords={r["x_name"]: _floats(r["x"]), r["y_name"]: _floats(r["y"])},
                          name="transient_periods", attrs={"units": "period", r["scan_name"]: r["scan"]})
        return da.assign_coords(captured=((r["x_name"], r["y_name"]), np.asarray(r["captured"], dtype=bool)))

    def parameters(self) -> pd.DataFrame:
        """The model parameters a spec's params can set: kind, default, range."""
        return pd.DataFrame(self._call("GET", "/parameters")["parameters"])

    # -- figures and files ------------------------------------------------------------------------
    def plot(self, study_id: str, what: str = "basin", format: str = "png", dpi: int = 150,
             path: str | os.PathLike | None = None, **query: Any) -> bytes:
        """A figure as the service draws it (`what`: basin, bifurcation, fractions, dsr, branches,
        sections, trajectory, samples, map; query values such as value=4.4 for a basin, value/x/y for a
        trajectory or view=coexistence for a map); the bytes, also written to `path` if given."""
        if what not in FIGURES:
            raise ValueError(f"what: {what!r} is not a figure ({', '.join(FIGURES)})")
        params = {**{k: v for k, v in query.items() if v is not None}, "format": format, "dpi": dpi}
        data = self._checked("GET", f"/studies/{study_id}/{what}", params=params).content
        if path is not None:
            Path(path).write_bytes(data)
        return data

    def export(self, study_id: str, format: str = "netcdf", table: str | None = None,
               variables: builtins.list[str] | None = None, path: str | os.PathLike | None = None,
               as_text: bool = False) -> xr.Dataset | pd.DataFrame | str:
        """Data to take away. netcdf: the whole study (or table=catalogue / events, or some
        `variables`) as an xarray.Dataset loaded in memory; csv: the catalogue (default) or
        the events as a DataFrame (the text with `as_text`). With `path` the file is also
        written there as the service sent it."""
        params: dict[str, Any] = {"format": format, **({"table": table} if table else {})}
        if variables:
            params["variables"] = ",".join(variables)
        data = self._checked("GET", f"/studies/{study_id}/export", params=params).content
        if path is not None:
            Path(path).write_bytes(data)
        if format == "netcdf":
            return _open_netcdf(data)
        text = data.decode()
        return text if as_text else pd.read_csv(io.StringIO(text))

    def download(self, study_id: str, resource: str, path: str | os.PathLike, **params: Any) -> Path:
        """Any result of a study saved to `path` as the service sends it: `resource` is
        export or a result endpoint (basin, bifurcation, dsr, ...), `params` its query
        (format=netcdf|csv|png|svg|pdf, value=..., table=...)."""
        query = {k: v for k, v in params.items() if v is not None}
        data = self._checked("GET", f"/studies/{study_id}/{resource}", params=query).content
        Path(path).write_bytes(data)
        return Path(path)

    def fractions(self, study_id: str, value2: float | None = None) -> xr.Dataset:
        """Basin fraction of every branch (and of unbounded / undetermined, not computed)
        along the scan with its standard error sqrt(S (1 - S) / N): `fraction` and
        `fraction_err` (branch, scan parameter), `n` (scan parameter). A map: the slice at `value2`."""
        f = self._call("GET", f"/studies/{study_id}/fractions", params=_at2(value2))
        scan = f["scan_name"]
        names = list(f["branches"]) + list(f["reserved"])
        values = [f["branches"][b] for b in f["branches"]] + [f["reserved"][r] for r in f["reserved"]]
        errors = [f.get("branches_err", {}).get(b) for b in f["branches"]] + \
                 [f.get("reserved_err", {}).get(r) for r in f["reserved"]]
        width = len(f["scan"])

        def table(rows: list) -> np.ndarray:
            return np.array([_floats(r) if r is not None else np.full(width, np.nan) for r in rows]).reshape(-1, width)

        return xr.Dataset({"fraction": (("branch", scan), table(values), {"long_name": "basin fraction"}),
                           "fraction_err": (("branch", scan), table(errors),
                                            {"long_name": "standard error of the basin fraction, sqrt(S (1 - S) / N)"}),
                           "n": ((scan,), _floats(f.get("n") or [None] * width),
                                 {"long_name": "initial values the fractions are over"})},
                          coords={"branch": names, scan: (scan, _floats(f["scan"]), {"long_name": scan})})

    def basin_stability(self, study_id: str, value2: float | None = None) -> pd.DataFrame:
        """Basin stability along the scan: one row per scan value and attractor (and for
        unbounded / undetermined, labels -2 / -3) with fraction, fraction_err (sqrt(S (1 - S)
        / N)) and n; for a sampled study also why its sampling stopped (n, target, budget).
        A map: the slice at `value2`."""
        return pd.DataFrame(self._call("GET", f"/studies/{study_id}/basin-stability", params=_at2(value2))["rows"])

    def samples(self, study_id: str, value: float, coords: builtins.list[str] | None = None, label: int | None = None,
                branch: int | None = None, value2: float | None = None) -> pd.DataFrame:
        """The initial states at the scan value nearest `value` (all, or one attractor's
        `label` or one `branch`'s): columns sample, label, branch and the state coordinates
        asked for (default all 4N), e.g. two to plot where the basin lies. A map: at the
        point (`value`, `value2`)."""
        params: dict[str, Any] = {"value": value, **_at2(value2)}
        if coords:
            params["coords"] = ",".join(coords)
        if label is not None:
            params["label"] = label
        if branch is not None:
            params["branch"] = branch
        r = self._call("GET", f"/studies/{study_id}/samples", params=params)
        frame = pd.DataFrame(r["rows"], columns=r["columns"])
        for c in ("sample", "label", "branch"):
            frame[c] = frame[c].astype(int)
        frame.attrs["scan"] = r["scan"]
        return frame

    def compare(self, studies: builtins.list[str], what: str = "fractions", value: float | None = None,
                coord: str = "x_s1", value2: float | None = None) -> xr.Dataset:
        """Two or more studies of one scan parameter side by side, from their stores (a map's
        slice at `value2`, one value for every map among them).
        fractions: `fraction` (study, response, scan parameter) by response class (P1, P2,
        chaotic, unbounded, ...; NaN where a study has no such scan value); bifurcation: every
        attractor's Poincare points of `coord`, one row a point (study, scan parameter, value,
        response, motion, period, fraction); basin: for two studies on one grid at `value`,
        each one's labels and responses and `change` (0 same response, 1 changed, -1 not
        computed in one)."""
        params: dict[str, Any] = {"studies": ",".join(studies), "what": what, "format": "netcdf", "coord": coord,
                                  **_at2(value2)}
        if value is not None:
            params["value"] = value
        return self._netcdf("/compare", params)

    def compare_plot(self, studies: builtins.list[str], what: str = "fractions", format: str = "png",
                     dpi: int = 150, path: str | os.PathLike | None = None, **query: Any) -> bytes:
        """The figure of `compare` as the service draws it (query: value, coord, value2 and the
        publication options width, height, font_size, title)."""
        params = {**{k: v for k, v in query.items() if v is not None}, "studies": ",".join(studies), "what": what,
                  "format": format, "dpi": dpi}
        data = self._checked("GET", "/compare", params=params).content
        if path is not None:
            Path(path).write_bytes(data)
        return data

    def map(self, study_id: str, x: float | None = None, y: float | None = None) -> xr.Dataset:
        """The two-parameter map of a study with scan2: dims (scan2, scan, x, y) in the study's
        names (e.g. eps, omega, x_s1, v_s1), or one initial value with x and y. Per cell
        `response` (period n >= 1; -4 quasi-periodic, -5 chaotic, -2 unbounded, -3
        undetermined, -1 not computed: CF flag_values / flag_meanings), `label`, `motion`,
        `period`, `dsr`; per parameter point `n_attractors` (coexisting attractors),
        `n_unbounded`, `n_undetermined`, `n_computed`."""
        params: dict[str, Any] = {"format": "netcdf"}
        params.update({k: v for k, v in (("x", x), ("y", y)) if v is not None})
        return self._netcdf(f"/studies/{study_id}/map", params)

    def open(self, study_id: str) -> xr.Dataset:
        """The whole study, lazily over HTTP (only the chunks a computation touches are read),
        in the same view as `export` and the queries (api.views.named)."""
        options = {"headers": {"Authorization": f"Bearer {self._token}"}} if self._token else {}
        return views.named(xr.open_zarr(f"{self.url}/studies/{study_id}/zarr", storage_options=options))

    def _netcdf(self, path: str, params: dict) -> xr.Dataset:
        return _open_netcdf(self._checked("GET", path, params=params).content)


def _open_netcdf(data: bytes) -> xr.Dataset:
    with xr.open_dataset(io.BytesIO(data), engine="h5netcdf") as ds:
        return ds.load()


def _at2(value2: float | None) -> dict:
    """A map's value2 in a query (none for a one-axis study)."""
    return {} if value2 is None else {"value2": value2}


def _json(r: httpx.Response) -> Any:
    return r.json() if r.content else None


def _floats(values: list) -> np.ndarray:
    """JSON numbers with null for NaN (the service's encoding) back to floats."""
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def step_text(step: dict | None) -> str:
    """The running step of a phase (the continuation's branch or curve), as the status lines
    append it: ", branch at eps 0.0412 (37/200 points)"; "" without one."""
    if not isinstance(step, dict) or "points" not in step:
        return ""
    where = f" at {step['parameter']} {step['value']:.4g}" if step.get("value") is not None else ""
    return f", {step.get('kind', 'step')}{where} ({step['points']}/{step.get('max_points', '?')} points)"


def phase_text(st: dict) -> str:
    """A study's phase with its own progress, as `pgt status`, `pgt wait` and the page show it:
    "labelling 3/9 steps", "integrating 120/288 cells", "continuation 1/3 steps, branch at eps
    0.0412 (37/200 points)", "compiling kernels", "queued"."""
    phase = st.get("phase") or st["state"]
    current = (st.get("progress") or {}).get("phase")
    if current and current.get("name") == phase:
        return f"{phase} {current['done']}/{current['total']} {current['unit']}{step_text(current.get('step'))}"
    return phase


class _Progress:
    """Cells done of a study as a tqdm bar (tqdm.auto picks the notebook widget where one can
    be shown), or a line on stderr without tqdm."""

    def __init__(self, study_id: str) -> None:
        self.study_id = study_id
        self._bar: Any = None
        self._line: Callable[[str], Any] | None = None
        try:
            from tqdm.auto import tqdm
        except ImportError:  # tqdm is a dependency, but a trimmed environment may lack it
            self._tqdm = None
        else:
            self._tqdm = tqdm

    def update(self, st: dict) -> None:
        p = st["progress"]
        phase = phase_text(st)
        if self._tqdm is not None:
            if self._bar is None:
                self._bar = self._tqdm(total=p["cells_total"], initial=p["cells_done"], unit="cells",
                                       desc=self.study_id[:8], leave=True)
            self._bar.n = p["cells_done"]
            self._bar.set_postfix_str(phase, refresh=False)
            self._bar.refresh()
            return
        eta = p.get("eta_seconds")
        sys.stderr.write(f"\r{phase:>30} {p['fraction']:6.1%} {p['cells_done']}/{p['cells_total']} cells"
                         f" ETA {'--' if eta is None else f'{eta:.0f} s'}   ")
        sys.stderr.flush()
        self._line = sys.stderr.write

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self._line is not None:
            self._line("\n")
