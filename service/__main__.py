"""`python -m service`: the REST service with embedded defaults (LocalCluster, SQLite,
./data), or whatever the PGT_* environment says."""

from __future__ import annotations

import argparse
import os
import sys

from .settings import Settings, SettingsError

# The event loop and the threads beside it (the fast lane's registry reads, the request pool)
# share the GIL: a thread that released it (every SQLite call) waits for the loop to hand it
# back, up to the switch interval each time. 1 ms instead of Python's 5 ms: status p99 under
# forty figure clients 105 ms instead of 148 ms (bench/load.py, one run each).
SWITCH_INTERVAL = 0.001


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m service")
    parser.add_argument("--host", default=os.environ.get("PGT_HOST", "127.0.0.1"))
    parser.add_argument("--port", type=int, default=int(os.environ.get("PGT_PORT", "8000")))
    parser.add_argument("--status-port", type=int, default=int(os.environ.get("PGT_STATUS_PORT", "0")) or None,
                        help="also serve status, list, health and ready on this port, from a process of its own: "
                             "never behind other requests (service/status_listener.py); default: none")
    args = parser.parse_args()
    try:
        settings = Settings.from_env()
    except SettingsError as err:
        print(f"pgt-study: {err}", file=sys.stderr)
        sys.exit(2)  # a configuration error, as the refusals below
    # safe by default: off loopback, no start without a real token (and no plaintext scheduler
    # off loopback); the refusal says what to set, and the exit code is a configuration error's
    problems = settings.exposure_problems(args.host)
    if problems:
        for problem in problems:
            print(f"pgt-study: refusing to start: {problem}", file=sys.stderr)
        sys.exit(2)
    # the app's stack (FastAPI, Dask, zarr, Numba) imported only now: a refusal above is at once
    import uvicorn

    from . import status_listener
    from .app import create_app

    sys.setswitchinterval(SWITCH_INTERVAL)
    app = create_app(settings)
    print(f"pgt-study service on http://{args.host}:{args.port} (docs at /docs); data in {settings.data_root}",
          flush=True)
    if args.status_port:
        listener = status_listener.start(app, args.host, args.status_port)
        print(f"status listener on http://{args.host}:{args.status_port} (process {listener.pid})", flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")


if __name__ == "__main__":
    main()
