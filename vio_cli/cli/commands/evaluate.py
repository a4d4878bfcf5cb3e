"""`vio evaluate ESTIMATE... GROUNDTRUTH`: accuracy against ground truth (ATE, RPE, relative error, NEES)."""

from __future__ import annotations

from pathlib import Path

import click

from vio_cli.cli.common import InputPath, choices, config_option, console, output_path, set_option
from vio_cli.cli.progress import ProgressBars
from vio_cli.config import field_range, load_config
from vio_cli.evaluation.config import EvaluateConfig


def _segments(value: str | None) -> dict:
    """--segments L1,L2,... as load_config's options (its errors name --segments)."""
    if value is None:
        return {}
    parts = [x.strip() for x in value.split(",")]
    if any(not x for x in parts):  # "1,,2" or a trailing comma: a length left out, not a list of two
        raise click.BadParameter(f"a length is missing in {value!r}, e.g. 10,40,90", param_hint="--segments")
    try:
        lengths = [float(x) for x in parts]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated lengths in metres, got {value!r}",
                                 param_hint="--segments") from None
    problem = field_range(EvaluateConfig, "relative_error.segment_lengths_m").problem(lengths)
    if problem is not None:
        raise click.BadParameter(f"lengths {problem}, e.g. 10,40,90", param_hint="--segments")
    return {"relative_error.segment_lengths_m": ("--segments", lengths)}


@click.command("evaluate")
@click.argument("paths", nargs=-1, required=True, type=InputPath(path_type=Path), metavar="ESTIMATE... GROUNDTRUTH")
@click.option("-o", "--outdir", type=click.Path(file_okay=False), default="evaluation",
              callback=output_path("folder"), show_default=True, help="Folder for metrics.json and the PNGs.")
@click.option("--align", type=click.Choice(choices(EvaluateConfig, "align")), default=None,
              help="Alignment before ATE/RPE (default from the config: posyaw).")
@click.option("--segments", default=None, metavar="L1,L2,...",
              help="Sub-trajectory lengths (m) of the relative error, e.g. 10,40,90 (default: 10..50% of the path).")
@click.option("--labels", default=None, metavar="A,B,...", help="Names of the estimates in the table and plots.")
@config_option
@set_option
def command(paths, outdir, align, segments, labels, config_path, overrides):
    """Compare ESTIMATE(s) with GROUNDTRUTH (the last argument).

    ESTIMATE: a TUM trajectory or a `vio optimize` output folder (trajectory.tum, and states.csv,
    covariance.csv, timing.csv when present). GROUNDTRUTH: a EuRoC ASL folder, a EuRoC ground-truth
    CSV or a TUM file. Writes OUTDIR/metrics.json and PNGs; prints a summary on stderr.
    """
    from vio_cli.evaluation.table import metrics_tables
    from vio_cli.pipeline.evaluate import run_evaluate

    if len(paths) < 2:
        raise click.UsageError("give at least one ESTIMATE and the GROUNDTRUTH")
    estimates, groundtruth = list(paths[:-1]), paths[-1]
    label_list = None
    if labels is not None:
        label_list = [s.strip() for s in labels.split(",")]
        if len(label_list) != len(estimates) or not all(label_list):
            raise click.BadParameter(f"expected {len(estimates)} non-empty labels, got {labels!r}",
                                     param_hint="--labels")
    extra = list(overrides) + ([f"align={align}"] if align else [])
    with ProgressBars(console):  # the warnings about the inputs, printed before the summary
        options = load_config(EvaluateConfig, config_path, extra, _segments(segments))
        run = run_evaluate(estimates, groundtruth, outdir, options, label_list)
    for note in run.evaluation.metrics["notes"]:
        console.print(f"[yellow]note:[/] {note}")
    for table in metrics_tables(run.evaluation.metrics):
        console.print(table)
    console.print(run.describe())
