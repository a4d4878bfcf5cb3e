"""`vio run`: track -> preintegrate -> optimize -> evaluate, skipping stages that are up to date."""

from __future__ import annotations

from pathlib import Path

import click
from rich.markup import escape
from rich.table import Table

from vio_cli.cli.common import console
from vio_cli.config import load_config
from vio_cli.pipeline.config import PipelineConfig
from vio_cli.pipeline.runner import STAGES, run_pipeline


def _execute(name: str, args: tuple[str, ...]) -> None:
    """Run `vio <name> args...` in this process, exactly as a user would type it."""
    from vio_cli.cli.main import cli

    cmd = cli.commands.get(name)
    if cmd is None:
        raise click.ClickException(f"stage '{name}' is not available in this installation")
    cmd.main(args=list(args), prog_name=f"vio {name}", standalone_mode=False)


@click.command("run")
@click.argument("dataset", type=click.Path(file_okay=False))
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(file_okay=False), help="Output folder.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="Pipeline YAML (configs/pipeline.yaml): per-stage config files and chaining options.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a pipeline config key.")
@click.option("--from-stage", type=click.Choice(STAGES), default=None,
              help="Re-run this stage and all after it, even if up to date.")
@click.option("--tracks", "use_dataset_tracks", is_flag=True,
              help="Use the dataset's own tracks.csv (a simulated one) and skip the front end.")
def command(dataset, out_dir, config_path, overrides, from_stage, use_dataset_tracks):
    """Run the whole pipeline on DATASET (a EuRoC ASL folder), writing every stage's files into OUT.

    Evaluation runs only where the dataset has ground truth. A second run with nothing
    changed does no work and says so; editing a stage's config re-runs from that stage.
    """
    cfg = load_config(PipelineConfig, config_path, overrides)
    cfg_dir = Path(config_path).resolve().parent if config_path else None
    result = run_pipeline(Path(dataset), Path(out_dir), cfg, cfg_dir, _execute, from_stage=from_stage,
                          use_dataset_tracks=use_dataset_tracks, announce=console.print)
    table = Table(title=f"vio run: {dataset} -> {out_dir}")
    table.add_column("stage")
    table.add_column("status")
    table.add_column("why")
    table.add_column(escape("time [s]"), justify="right")
    for o in result.outcomes:
        table.add_row(o.name, o.status, escape(o.reason), f"{o.seconds:.1f}" if o.status == "ran" else "")
    console.print(table)
    if result.metrics:
        console.print(summary_table(result.metrics))
    if all(o.status != "ran" for o in result.outcomes):
        console.print("nothing to do: every stage is up to date")


def summary_table(metrics: dict) -> Table:
    from vio_cli.pipeline.report import accuracy_rows

    table = Table(title="accuracy")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for name, value in accuracy_rows(metrics):
        table.add_row(escape(name), value)
    return table
