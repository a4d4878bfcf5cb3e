"""`vio report`: gather many runs' metrics.json into one table (Markdown and CSV too)."""

from __future__ import annotations

import math
from pathlib import Path

import click
from rich.markup import escape
from rich.table import Table

from vio_cli.cli.common import InputPath, console, output_path


@click.command("report")
@click.argument("results_dirs", nargs=-1, required=True, type=InputPath(file_okay=False))
@click.option("--lengths", default="", metavar="L1,L2,...",
              help="Relative-error columns at these segment lengths in metres (default: the middle length).")
@click.option("-o", "--out", "out_prefix", type=click.Path(dir_okay=False), default=None,
              callback=output_path("file"),
              help="Write OUT.md and OUT.csv (default: report.md and report.csv in the first RESULTS_DIR).")
def command(results_dirs, lengths, out_prefix):
    """Table of the metrics.json found below each RESULTS_DIR.

    Rows are sequences (the folders holding the metrics); each RESULTS_DIR is one
    configuration or method (a group of columns): ATE, relative error, update time.
    """
    from vio_cli.pipeline.report import write_report

    try:
        lengths_m = [float(x) for x in lengths.split(",") if x.strip()]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated numbers, got {lengths!r}", param_hint="--lengths") from None
    if not all(math.isfinite(L) and L > 0 for L in lengths_m):
        raise click.BadParameter(f"segment lengths must be positive metres, got {lengths!r}", param_hint="--lengths")
    prefix = Path(out_prefix) if out_prefix else Path(results_dirs[0]) / "report"
    header, rows, written = write_report([Path(d) for d in results_dirs], lengths_m, prefix)
    table = Table(title=f"vio report ({len(rows)} sequences)")
    for i, h in enumerate(header):
        table.add_column(escape(h), justify="left" if i == 0 else "right")
    for r in rows:
        table.add_row(*(escape(c) for c in r))
    console.print(table)
    console.print(f"written: {', '.join(str(p) for p in written)}")
