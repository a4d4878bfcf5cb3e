"""Writing the outputs of `vio evaluate`: metrics.json and the PNGs.

Everything is rendered in memory first and only then written, each file through atomic_output,
so a failure (bad input found late, a plotting error) leaves no partial output behind.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from vio_cli.io.atomic import ensure_output_dir, atomic_output

METRICS_FILE = "metrics.json"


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


def metrics_json(metrics: dict) -> str:
    return json.dumps(_jsonable(metrics), indent=2) + "\n"


def render_outputs(evaluation, plots: bool = True, dpi: int = 110, tail_probability: float = 0.025) -> dict:
    """file name -> bytes of every output."""
    out = {METRICS_FILE: metrics_json(evaluation.metrics).encode()}
    if plots:
        from vio_cli.evaluation.plots import figures, plt

        figs = figures(evaluation, tail_probability)
        try:
            for name, fig in figs.items():
                buf = io.BytesIO()
                fig.savefig(buf, format="png", dpi=dpi)
                out[name] = buf.getvalue()
        finally:
            for fig in figs.values():
                plt.close(fig)
    return out


def write_outputs(outdir: str | Path, files: dict) -> list[Path]:
    outdir = Path(outdir)
    ensure_output_dir(outdir)
    written = []
    for name, data in files.items():
        with atomic_output(outdir / name) as tmp:
            tmp.write_bytes(data)
        written.append(outdir / name)
    return written
