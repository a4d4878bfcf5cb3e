"""`vio optimize`: iSAM2 / batch / fixed-lag smoothing with preintegrated IMU and structureless vision factors."""

from __future__ import annotations

import click

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.solvers import solver_names
from vio_cli.cli.common import InputPath, choices, config_number, config_option, console, output_path, set_option
from vio_cli.cli.progress import ProgressBars
from vio_cli.config import load_config


@click.command("optimize")
@click.argument("dataset", type=InputPath())  # an ASL folder or a ROS bag (file or ROS 2 folder)
@click.option("--preintegrated", "preintegrated", required=True, type=click.Path(dir_okay=False),
              help="Preintegrated intervals (.npz from `vio preintegrate`) between the keyframes.")
@click.option("--tracks", "tracks", required=True, type=click.Path(dir_okay=False),
              help="tracks.csv: timestamp_ns,feature_id,u,v (undistorted cam0 pixels at the keyframes).")
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              callback=output_path("folder"),
              help="Output folder: trajectory.tum, states.csv, covariance.csv, trajectory_newest.tum, "
                   "covariance_smoothed.csv, timing.csv, run.yaml.")
@click.option("--solver", type=click.Choice(solver_names()), default=None,
              help="isam2 (one update per keyframe, full smoothing), batch Levenberg-Marquardt, or fixed-lag: iSAM2 "
                   "over a sliding window of --lag seconds (older keyframes marginalised). [config: solver]")
@click.option("--lag", "lag", type=config_number(OptimizeConfig, "fixed_lag.lag_s"), default=None,
              metavar="SECONDS",
              help="Window of --solver fixed-lag in seconds. [config: fixed_lag.lag_s]")
@click.option("--imu-factor", "imu_factor", type=click.Choice(choices(OptimizeConfig, "imu_factor")), default=None,
              help="Our eq. 45 factor from the .npz, or GTSAM's ImuFactor from the raw samples. [config: imu_factor]")
@click.option("--init", "init", type=click.Choice(choices(OptimizeConfig, "init")), default=None,
              help="First state: auto (default): static where the IMU stands still at the first keyframe, else "
                   "visual-inertial; static: from a still period at the start; visual-inertial: from the tracks and "
                   "the IMU over the first keyframes (a moving start); groundtruth: the dataset's (studies). "
                   "[config: init]")
@click.option("--imu-only", "imu_only", is_flag=True, default=None,
              help="Accept tracks that make no vision factor (an IMU-only estimate); refused otherwise. "
                   "[config: imu_only]")
@config_option
@set_option
def command(dataset, preintegrated, tracks, outdir, solver, lag, imu_factor, init, imu_only, config_path, overrides):
    """Estimate all keyframe states (pose, velocity, IMU bias) of DATASET.

    Exit codes: 0 ok, 2 bad input, 3 numerical failure (indeterminant system, NaN, runaway bias).
    """
    from vio_cli.pipeline.optimize import run_optimize

    extra = [f"{k}={v}" for k, v in (("solver", solver), ("imu_factor", imu_factor), ("init", init)) if v]
    if imu_only:
        extra.append("imu_only=true")
    options = {} if lag is None else {"fixed_lag.lag_s": ("--lag", lag)}
    with ProgressBars(console) as bars:
        cfg = load_config(OptimizeConfig, config_path, list(overrides) + extra, options)
        run = run_optimize(dataset, preintegrated, tracks, outdir, cfg, hooks=bars.hooks)
    console.print(run.describe())
