"""The outputs of `vio evaluate` rendered in memory: metrics.json and the PNGs (written only once all
are rendered, so that a late failure, bad input or a plotting error, leaves no partial output)."""

from __future__ import annotations

import io

from vio_cli.io.metrics import METRICS_FILE, format_metrics_json


def render_outputs(evaluation, plots: bool = True, dpi: int = 110, tail_probability: float = 0.025) -> dict:
    """file name -> bytes of every output."""
    out = {METRICS_FILE: format_metrics_json(evaluation.metrics).encode()}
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
