"""`vio optimize`: iSAM2 / batch / fixed-lag smoothing with preintegrated IMU and structureless vision factors."""

from __future__ import annotations

import sys
import time

import click
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.errors import EXIT_NUMERICAL_FAILURE, BackendError
from vio_cli.backend.outputs import write_outputs
from vio_cli.backend.run import optimize_dataset
from vio_cli.cli.common import config_option, console, set_option
from vio_cli.config import load_config
from vio_cli.io.atomic import check_output_dir


class _KeyframeBar:
    """A rich progress bar with the keyframe rate, started at the first keyframe (so that input
    errors, raised while loading, print as one line without a bar)."""

    def __init__(self):
        self.progress = None
        self.start = time.perf_counter()

    def update(self, i: int, n: int) -> None:
        if self.progress is None:
            self.progress = Progress(TextColumn("optimize"), BarColumn(), MofNCompleteColumn(),
                                     TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), console=console)
            self.progress.start()
            self.task = self.progress.add_task("keyframes", total=n, rate="")
            self.start = time.perf_counter()
        rate = i / max(time.perf_counter() - self.start, 1e-9)
        self.progress.update(self.task, completed=i, total=n, rate=f"{rate:.1f} kf/s")

    def stop(self) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None


@click.command("optimize")
@click.argument("dataset", type=click.Path(file_okay=False))
@click.option("--preintegrated", "preintegrated", required=True, type=click.Path(dir_okay=False),
              help="Preintegrated intervals (.npz from `vio preintegrate`) between the keyframes.")
@click.option("--tracks", "tracks", required=True, type=click.Path(dir_okay=False),
              help="tracks.csv: timestamp_ns,feature_id,u,v (undistorted cam0 pixels at the keyframes).")
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              help="Output folder: trajectory.tum, states.csv, covariance.csv, trajectory_newest.tum, "
                   "covariance_smoothed.csv, timing.csv, run.yaml.")
@click.option("--solver", type=click.Choice(["isam2", "batch", "fixed-lag"]), default=None,
              help="iSAM2 (one update per keyframe, full smoothing), batch Levenberg-Marquardt, or iSAM2 over a "
                   "sliding window of --lag seconds (older keyframes marginalised). [config: solver]")
@click.option("--lag", "lag", type=click.FloatRange(min=0, min_open=True), default=None, metavar="SECONDS",
              help="Window of --solver fixed-lag in seconds. [config: fixed_lag.lag_s]")
@click.option("--imu-factor", "imu_factor", type=click.Choice(["ours", "gtsam"]), default=None,
              help="Our eq. 45 factor from the .npz, or GTSAM's ImuFactor from the raw samples. [config: imu_factor]")
@click.option("--init", "init", type=click.Choice(["groundtruth", "static"]), default=None,
              help="First state from the ground truth, or from a still period at the start. [config: init]")
@config_option
@set_option
def command(dataset, preintegrated, tracks, outdir, solver, lag, imu_factor, init, config_path, overrides):
    """Estimate all keyframe states (pose, velocity, IMU bias) of DATASET.

    Exit codes: 0 ok, 2 bad input, 3 numerical failure (indeterminant system, NaN, runaway bias).
    """
    extra = [f"{k}={v}" for k, v in (("solver", solver), ("imu_factor", imu_factor), ("init", init)) if v]
    if lag is not None:
        extra.append(f"fixed_lag.lag_s={lag!r}")
    cfg = load_config(OptimizeConfig, config_path, list(overrides) + extra)
    check_output_dir(outdir)  # fail before the optimisation, not after it
    bar = _KeyframeBar()
    try:
        res, run_info = optimize_dataset(dataset, preintegrated, tracks, cfg, bar.update)
    except BackendError as exc:
        bar.stop()
        click.echo(f"vio optimize: error: {exc}", err=True)
        sys.exit(EXIT_NUMERICAL_FAILURE)
    finally:
        bar.stop()
    write_outputs(outdir, res, run_info, smoothed_covariance=cfg.output.smoothed_covariance)
    console.print(f"{len(res.t_ns)} keyframes, {run_info['smart_factors']} vision factors, "
                  f"median update {run_info['median_update_ms']:.2f} ms ({cfg.solver}, imu factor {cfg.imu_factor}) "
                  f"-> {outdir}")
