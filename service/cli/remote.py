"""`pgt submit|list|status|wait|cancel|resume|delete|fetch`: a running service through
`api.client.Client` (`--url` or PGT_URL, else http://127.0.0.1:PGT_PORT; `--token` or
PGT_API_TOKEN). These import neither the worker nor Dask: they start in a fraction of a second.

A refusal of the service (ServiceError) and an unreachable service reach `pgt`'s exit-code
table (service/cli/__init__.py) as they are raised."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any, Callable

from api.client import Client, default_url, phase_text, token_is_sendable
from api.spec import load_spec

from .common import FAILED, OK, UNREACHABLE, CliError, count, first_line, format_seconds, positive

FETCH_FORMATS = {".nc": "netcdf", ".csv": "csv", ".png": "png", ".svg": "svg", ".pdf": "pdf"}
FETCHABLE = {  # what -> (endpoint, formats it comes in, default suffix)
    "dataset": ("export", ("netcdf",), ".nc"),
    "catalogue": ("export", ("csv", "netcdf"), ".csv"),
    "events": ("export", ("csv", "netcdf"), ".csv"),
    "basin": ("basin", ("netcdf", "png", "svg", "pdf"), ".png"),
    "bifurcation": ("bifurcation", ("netcdf", "png", "svg", "pdf"), ".png"),
    "map": ("map", ("netcdf", "png", "svg", "pdf"), ".png"),  # a two-parameter study (scan2); view: response
    **{w: (w, ("png", "svg", "pdf"), ".png") for w in ("fractions", "dsr", "branches", "sections")},
    "trajectory": ("trajectory", ("netcdf", "png", "svg", "pdf"), ".nc"),
    # transient chaos: the rates table as CSV (the client's frame of the JSON), the survival
    # curves as NetCDF, the survival figure
    "escape-rates": ("escape-rates", ("csv", "netcdf", "png", "svg", "pdf"), ".csv"),
    "lifetime": ("lifetime", ("netcdf", "png", "svg", "pdf"), ".png"),  # at --value
    "basin-stability": ("basin-stability", ("csv",), ".csv"),  # the route answers JSON rows: CSV here
    "orbit-continuation": ("orbit-continuation", ("netcdf", "png", "svg", "pdf"), ".png"),
    "compare": ("compare", ("netcdf", "png", "svg", "pdf"), ".png"),  # this study --with others
}
# --view: the view of a result that has several, the first the default
VIEWS = {"map": ("response", "coexistence", "dsr"), "orbit-continuation": ("branches", "curves"),
         "compare": ("fractions", "bifurcation", "basin")}
# results served as JSON only that `fetch` writes as CSV from the client's DataFrame
AS_FRAME: dict[str, Callable[..., Any]] = {
    "escape-rates": Client.escape_rates,
    "basin-stability": Client.basin_stability,
}
# what a two-parameter map (scan2) serves one slice or point of, at --value2: its routes take
# value2 (a map without it is the route's 422 at value2, a one-axis study with it too); events
# come from /events with it (one slice's), from /export without (every slice's, both values)
ON_SLICE = ("basin", "bifurcation", "fractions", "dsr", "branches", "sections", "trajectory", "escape-rates",
            "lifetime", "basin-stability", "events", "compare")

Handler = Callable[[argparse.Namespace, Client], int]


def service_url(text: str) -> str:
    """--url: an http(s) URL with a host and, if any, a numeric port (a usage error, not a
    traceback from deep inside the HTTP client)."""
    import httpx

    try:
        url = httpx.URL(text)
        url.port  # noqa: B018 -- parses the port
    except (httpx.InvalidURL, ValueError, TypeError) as err:
        raise argparse.ArgumentTypeError(f"{text!r} is not a URL ({first_line(err)})") from None
    if url.scheme not in ("http", "https") or not url.host:
        raise argparse.ArgumentTypeError(f"{text!r} is not an http:// or https:// URL with a host")
    return text


def bearer_token(text: str) -> str:
    """A token that a header can carry; else a usage error (rc 2) that never echoes it. argparse
    passes the default (PGT_API_TOKEN) through here too."""
    if not token_is_sendable(text):
        raise argparse.ArgumentTypeError("the token (--token or PGT_API_TOKEN) contains a line break, a space or a "
                                         "control character; a token read from a file often ends in a newline")
    return text


def _client(args: argparse.Namespace) -> Client:
    return Client(args.url, token=args.token, timeout=args.timeout_http, retries=args.retries)


def _with_client(fn: Handler) -> Callable[[argparse.Namespace], int]:
    return lambda args: fn(args, _client(args))


def status_line(st: dict) -> str:
    p = st["progress"]
    eta = p.get("eta_seconds")
    phase = phase_text(st)
    current = p.get("phase")
    what = f" ({current['name']})" if current and st["state"] == "running" else ""
    line = (f"{st['id']} {st['state']}{f' ({phase})' if phase and phase != st['state'] else ''} "
            f"{p['fraction']:.1%} {p['cells_done']}/{p['cells_total']} cells ETA{what} {format_seconds(eta)}")
    line += f" ({st['error']})" if st.get("error") else ""
    if st.get("stale"):
        line += f" [stale {st['stale']['seconds']:.0f} s: the registry has taken no progress since]"
    return line


def submit(args: argparse.Namespace, c: Client) -> int:
    spec = load_spec(args.spec)  # validated here first: a typo is one line before any request
    sid = c.submit(spec.model_dump(exclude_none=True), priority=args.priority, key=args.key)
    print(sid)
    return _wait(args, c, sid) if args.wait else OK


def list_studies(args: argparse.Namespace, c: Client) -> int:
    for st in c.list(state=args.state, limit=args.limit):
        print(f"{status_line(st)}  {st.get('name') or ''}".rstrip())
    return OK


def status(args: argparse.Namespace, c: Client) -> int:
    st = c.status(args.study_id)
    print(json.dumps(st, indent=1) if args.json else status_line(st))
    return OK


def _wait(args: argparse.Namespace, c: Client, study_id: str) -> int:
    try:
        st = c.wait(study_id, timeout=args.timeout, progress=not args.quiet)
    except TimeoutError as err:
        raise CliError(str(err), UNREACHABLE) from None
    if st["state"] != "done":
        print(f"pgt: study {study_id} {st['state']}" + (f": {st['error']}" if st.get("error") else ""),
              file=sys.stderr)
        return FAILED
    print(status_line(st), file=sys.stderr)
    return OK


def wait(args: argparse.Namespace, c: Client) -> int:
    return _wait(args, c, args.study_id)


def cancel(args: argparse.Namespace, c: Client) -> int:
    st = c.cancel(args.study_id)
    print(f"{st['id']} {st['state']}" + (" (cancel requested)" if st.get("cancel_requested") else ""))
    return OK


def resume(args: argparse.Namespace, c: Client) -> int:
    st = c.resume(args.study_id)
    print(f"{st['id']} {st['state']}")
    return OK


def delete(args: argparse.Namespace, c: Client) -> int:
    c.delete(args.study_id)
    print(f"{args.study_id} deleted")
    return OK


def _view(args: argparse.Namespace) -> str | None:
    views = VIEWS.get(args.what)
    if views is None:
        if args.view is not None:
            raise CliError(f"fetch --view: {args.what} has one view; --view is for {', '.join(VIEWS)}")
        return None
    if args.view is None:
        return views[0]
    if args.view not in views:
        raise CliError(f"fetch --what {args.what} --view {args.view}: the views are {', '.join(views)}")
    return str(args.view)


def fetch(args: argparse.Namespace, c: Client) -> int:
    endpoint, formats, suffix = FETCHABLE[args.what]
    view = _view(args)
    needs_value = args.what in ("basin", "lifetime") or view == "basin"
    if needs_value and args.value is None:
        raise CliError(f"fetch --what {args.what}{f' --view {view}' if view == 'basin' else ''}: give the scan "
                       "value with --value")
    if args.value2 is not None and args.what not in ON_SLICE:
        raise CliError(f"fetch --what {args.what} takes no --value2 (a map's scan2 value); it is for "
                       f"{', '.join(ON_SLICE)}")
    if args.what == "trajectory":
        return _trajectory(args, c)
    others = [s for s in (args.others or "").split(",") if s]
    if args.what == "compare" and not others:
        raise CliError("fetch --what compare: name the other studies with --with ID[,ID...]")
    if others and args.what != "compare":
        raise CliError(f"fetch --with: only --what compare takes other studies, not {args.what}")
    at = f"-{args.value:g}" if args.value is not None and needs_value else ""
    at += f"-{args.value2:g}" if args.value2 is not None else ""
    name = f"compare-{view}" if args.what == "compare" else f"{args.what}{f'-{view}' if view and view != VIEWS[args.what][0] else ''}"
    out = args.out or f"{args.study_id}-{name}{at}{suffix}"
    fmt = FETCH_FORMATS.get(os.path.splitext(out)[1].lower())
    if fmt not in formats:
        wanted = ", ".join(s for s, f in FETCH_FORMATS.items() if f in formats)
        raise CliError(f"--out {out}: {args.what} comes as {wanted}")
    try:
        if fmt == "csv" and args.what in AS_FRAME:
            AS_FRAME[args.what](c, args.study_id, value2=args.value2).to_csv(out, index=False)
        elif args.what == "events" and args.value2 is not None:
            if fmt != "csv":
                raise CliError(f"--out {out}: one slice's events (--value2) come as .csv")
            c.events(args.study_id, basin_changes=True, value2=args.value2).to_csv(out, index=False)
        elif args.what == "compare":
            # /compare is not under /studies/{id}: the client's figure call sends any format
            c.compare_plot([args.study_id, *others], view or "fractions", format=fmt, dpi=args.dpi, path=out,
                           value=args.value if view == "basin" else None,
                           coord=args.coord if view == "bifurcation" else None, value2=args.value2)
        else:
            c.download(args.study_id, endpoint, out, **_query(args, endpoint, fmt, view))
    except ConnectionError:
        raise
    except OSError as err:  # the service answered; the file cannot be written here
        raise CliError(f"--out {out}: cannot write it ({err.strerror or type(err).__name__})") from None
    print(out)
    return OK


def _query(args: argparse.Namespace, endpoint: str, fmt: str, view: str | None) -> dict:
    """The query of a result under /studies/{id}/ (None values are not sent)."""
    query: dict = {"format": fmt}
    if endpoint == "export":
        query["table"] = args.what
    elif fmt != "netcdf":
        query["dpi"] = args.dpi
    if endpoint == "basin":
        query["value"] = args.value
    if endpoint == "bifurcation":
        query.update({"coord": args.coord, "x": args.x, "y": args.y})  # None: not sent
    if endpoint == "map":
        query.update({"x": args.x, "y": args.y, "view": view})
    if endpoint == "lifetime":
        query["value"] = args.value
    if args.what in ON_SLICE:
        query["value2"] = args.value2  # None: not sent
    if endpoint == "orbit-continuation" and fmt != "netcdf":
        query["view"] = view
    return query


def _trajectory(args: argparse.Namespace, c: Client) -> int:
    """One cell's time series: NetCDF from the client's Dataset (every state coordinate, the
    spectrum), or the service's figure."""
    if args.value is None or args.x is None or args.y is None:
        raise CliError("fetch --what trajectory: give the cell with --value (scan), --x and --y")
    at2 = f"-{args.value2:g}" if args.value2 is not None else ""
    out = args.out or f"{args.study_id}-trajectory-{args.value:g}{at2}-{args.x:g}-{args.y:g}.nc"
    fmt = FETCH_FORMATS.get(os.path.splitext(out)[1].lower())
    if fmt not in FETCHABLE["trajectory"][1]:
        raise CliError(f"--out {out}: trajectory comes as .nc, .png, .svg, .pdf")
    query = {"value": args.value, "x": args.x, "y": args.y, "periods": args.periods, "coord": args.coord or "x_s1",
             "value2": args.value2}
    try:
        if fmt == "netcdf":
            ds = c.trajectory(args.study_id, args.value, args.x, args.y, periods=args.periods,
                              coord=args.coord or "x_s1", value2=args.value2)
            ds.to_netcdf(out, engine="h5netcdf")
        else:
            c.download(args.study_id, "trajectory", out, format=fmt, dpi=args.dpi, **query)
    except ConnectionError:
        raise
    except OSError as err:
        raise CliError(f"--out {out}: cannot write it ({err.strerror or type(err).__name__})") from None
    print(out)
    return OK


def _parser(sub: Any, name: str, help: str, handler: Handler, study_id: bool = True) -> argparse.ArgumentParser:
    """A subcommand speaking to the service: the study id (unless not) and the service's options."""
    p = sub.add_parser(name, help=help)
    if study_id:
        p.add_argument("study_id", help="the study's id (as `pgt submit` printed it)")
    p.add_argument("--url", type=service_url, default=default_url(), help="the service (default: $PGT_URL, else "
                   "http://127.0.0.1:$PGT_PORT; now %(default)s)")
    p.add_argument("--token", type=bearer_token, default=os.environ.get("PGT_API_TOKEN") or None,
                   help="bearer token (default: $PGT_API_TOKEN)")
    p.add_argument("--retries", type=count, default=3, help="tries after the first on transient failures "
                   "(connection refused, 502/503/504, 429); default %(default)s")
    p.add_argument("--timeout-http", type=float, default=120.0, help=argparse.SUPPRESS)
    p.set_defaults(handler=_with_client(handler))
    return p


def add_commands(sub: Any) -> None:
    p_submit = _parser(sub, "submit", "submit a study to the service; prints its id", submit, study_id=False)
    p_submit.add_argument("spec", help="study spec, YAML or JSON file")
    p_submit.add_argument("--priority", type=int, default=0, help="higher runs first")
    p_submit.add_argument("--key", help="idempotency key: the same key again gives the same study")
    p_submit.add_argument("--wait", action="store_true", help="then wait for it (as `pgt wait`)")
    p_list = _parser(sub, "list", "list the service's studies, newest first", list_studies, study_id=False)
    p_list.add_argument("--state", choices=("queued", "running", "done", "failed", "cancelled"))
    p_list.add_argument("--limit", type=positive, default=50)
    p_status = _parser(sub, "status", "one line: state, phase, progress, ETA", status)
    p_status.add_argument("--json", action="store_true", help="the whole status as JSON")
    for p in (_parser(sub, "wait", "wait for a study (progress on stderr); exit 1 unless done", wait), p_submit):
        p.add_argument("--timeout", type=float, help="give up after this many seconds (exit 3)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")
    _parser(sub, "cancel", "cancel a queued or running study", cancel)
    _parser(sub, "resume", "resume a failed or cancelled study of a running service", resume)
    _parser(sub, "delete", "delete a study that is not running, with its store", delete)
    p_fetch = _parser(sub, "fetch", "save results: the dataset (NetCDF), tables (CSV/NetCDF) or figures of any "
                      "result (docs/guide.md, \"Every result with pgt fetch\")", fetch)
    p_fetch.add_argument("--what", choices=sorted(FETCHABLE), default="dataset", help="default: dataset")
    p_fetch.add_argument("--out", help="the file; its suffix picks the format (.nc, .csv, .png, .svg, .pdf); "
                         "default ID-WHAT.nc for the dataset, .csv for tables, .png for figures")
    p_fetch.add_argument("--value", type=float, help="basin, lifetime, trajectory, compare --view basin: the "
                         "scan value")
    p_fetch.add_argument("--value2", type=float, help="a two-parameter map (scan2): the second parameter's value "
                         "of the slice or point (basin, lifetime, trajectory: the point (--value, --value2); "
                         "the views along the scan: the slice; compare: every map's slice)")
    p_fetch.add_argument("--view", help="map: response (default), coexistence or dsr; orbit-continuation: "
                         "branches (default) or curves; compare: fractions (default), bifurcation or basin")
    p_fetch.add_argument("--with", dest="others", metavar="ID[,ID...]", help="compare: the other studies "
                         "(two in all for --view basin)")
    p_fetch.add_argument("--coord", help="bifurcation, compare --view bifurcation: the stored coordinate; "
                         "trajectory: the spectrum's (default x_s1)")
    p_fetch.add_argument("--x", type=float, help="bifurcation, map, trajectory: one initial value's x")
    p_fetch.add_argument("--y", type=float, help="bifurcation, map, trajectory: one initial value's y")
    p_fetch.add_argument("--periods", type=positive, default=64, help="trajectory: forcing periods drawn "
                         "(default %(default)s)")
    p_fetch.add_argument("--dpi", type=int, default=150, help="figures: PNG resolution")
