"""`python -m service`: the REST service with embedded defaults (LocalCluster, SQLite,
./data), or whatever the PGT_* environment says."""

from __future__ import annotations

import argparse
import os

import uvicorn

from .app import create_app
from .settings import Settings


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m service")
    parser.add_argument("--host", default=os.environ.get("PGT_HOST", "127.0.0.1"))
    parser.add_argument("--port", type=int, default=int(os.environ.get("PGT_PORT", "8000")))
    args = parser.parse_args()
    settings = Settings.from_env()
    print(f"pgt-study service on http://{args.host}:{args.port} (docs at /docs); data in {settings.data_root}",
          flush=True)
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level="warning")


if __name__ == "__main__":
    main()
