"""`vio paper FIGURE`: one of the paper's experiments -> FIGURE.png, FIGURE.csv, summary.md."""

from __future__ import annotations

import click

from vio_cli.cli.common import console

# the figures vio_cli.studies.paper.FIGURES computes (listed here so that --help imports nothing heavy)
FIGURE_NAMES = ("fig11", "fig12", "fig13")


@click.command("paper")
@click.argument("figure", type=click.Choice(FIGURE_NAMES))
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for FIGURE.png, FIGURE.csv and summary.md.")
@click.option("--runs", type=click.IntRange(min=1, max=1_000_000), default=None,
              help="Monte Carlo trials (default: the figure's own; smaller with --quick).")
@click.option("--quick", is_flag=True, help="A reduced version (what the test suite runs).")
def command(figure, out_dir, runs, quick):
    """Reproduce one of the paper's figures: fig11 (first-order bias correction), fig12 (Euler-angle
    integration error; log-likelihood under rigid transformations), fig13 (KL divergence of the
    rotation covariance near gimbal lock). summary.md puts our figures beside the paper's statements.
    """
    from vio_cli.studies.paper import FIGURES, run_paper_figure

    assert set(FIGURES) == set(FIGURE_NAMES)
    result, written = run_paper_figure(figure, out_dir, quick=quick, runs=runs)
    console.print(result.summary.strip().splitlines()[-1], soft_wrap=True, highlight=False)
    console.print(f"vio paper {figure}: {', '.join(str(p) for p in written)}", soft_wrap=True, highlight=False)
