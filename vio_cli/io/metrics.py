"""metrics.json, written by `vio evaluate` (schema vio-evaluate-metrics/1) and read by `vio report`
and `vio run`. Non-finite numbers are written as null."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from vio_cli.io.errors import InputError
from vio_cli.io.textfile import read_input_text

METRICS_FILE = "metrics.json"
SCHEMA = "vio-evaluate-metrics/1"


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def format_metrics_json(metrics: dict) -> str:
    return json.dumps(_jsonable(metrics), indent=2) + "\n"


def read_metrics_json(path: str | Path) -> dict:
    path = Path(path)
    try:
        doc = json.loads(read_input_text(path))
    except json.JSONDecodeError as exc:
        raise InputError(path, f"invalid JSON: {exc.msg}", line=exc.lineno) from None
    if not isinstance(doc, dict):
        raise InputError(path, "expected a JSON object (a metrics.json written by vio evaluate)")
    return doc
