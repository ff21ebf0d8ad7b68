"""JSON for the results: NaN and inf as null, numpy as Python, encoded to bytes once.

Large results are encoded off the event loop (in the request thread pool or in the render
processes, which return the bytes): an encoding on the loop stalls every other request,
status and health included."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from starlette.responses import Response


def clean(value: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy -> Python."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return clean(value.tolist())
    if isinstance(value, (np.floating, float)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def encode(value: Any) -> bytes:
    """The JSON bytes of a result (as Starlette's JSONResponse writes them)."""
    return json.dumps(clean(value), ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode()


class EncodedJSON(Response):
    media_type = "application/json"


def json_response(value: Any) -> Response:
    """A result encoded here: call it on a worker thread (`run_in_threadpool(json_response, x)`)."""
    return EncodedJSON(encode(value) if not isinstance(value, bytes) else value)
