"""`vio preintegrate`: IMU preintegration between consecutive keyframes -> vio-preintegrated/1 .npz."""

from __future__ import annotations

from pathlib import Path

import click

from vio_cli.cli.common import (
    InputPath,
    Number,
    bag_source_options,
    config_option,
    console,
    open_source,
    output_path,
    parse_vector3,
    set_option,
)
from vio_cli.cli.progress import ProgressBars
from vio_cli.config import Range, load_config
from vio_cli.data.ranges import ACC_BIAS_M_S2, GYRO_BIAS_RAD_S
from vio_cli.imu.config import ImuConfig


def intervals_table(pre):
    """A table of the intervals: dt, samples, rotation angle, |dv|, |dp|."""
    import numpy as np
    from rich.table import Table

    from vio_cli.geometry import so3

    table = Table(title=f"{len(pre)} preintegrated intervals")
    for name in ("k", "t_i [ns]", "dt [s]", "samples", "rotation [deg]", "|dv| [m/s]", "|dp| [m]"):
        table.add_column(name, justify="right")
    angle = np.degrees(np.linalg.norm(so3.log(pre.dR), axis=1))
    dv = np.linalg.norm(pre.dv, axis=1)
    dp = np.linalg.norm(pre.dp, axis=1)
    for k in range(len(pre)):
        table.add_row(str(k), str(int(pre.t_i_ns[k])), f"{pre.dt[k]:.4f}", str(int(pre.num_samples[k])),
                      f"{angle[k]:.3f}", f"{dv[k]:.4f}", f"{dp[k]:.4f}")
    return table


# keyframe rates (Hz) and bias estimates: beyond these no IMU or vehicle is
KEYFRAME_RATE = Range(0, 100_000, lo_open=True, unit="Hz")


@click.command("preintegrate")
@click.argument("dataset", type=InputPath())  # an ASL folder or a ROS bag (file or ROS 2 folder)
@click.option("--keyframes", "keyframes_path", type=click.Path(dir_okay=False), default=None,
              help="Keyframe times: a tracks.csv (its distinct timestamps) or a file of integer ns timestamps, "
                   "one per line.")
@click.option("--rate", "rate_hz", type=Number(KEYFRAME_RATE), default=None,
              help="Keyframes at a fixed rate [Hz] from the first IMU sample (with --bias-from-groundtruth: "
                   "over the span covered by both IMU and ground truth).")
@click.option("--bias-gyro", default=None, metavar="X,Y,Z", help="Gyroscope bias estimate [rad/s] (default 0,0,0).")
@click.option("--bias-acc", default=None, metavar="X,Y,Z", help="Accelerometer bias estimate [m/s^2] (default 0,0,0).")
@click.option("--bias-from-groundtruth", is_flag=True, help="Use the ground-truth bias at each t_i (studies).")
@config_option
@set_option
@click.option("--summary", is_flag=True, help="Print a table of the intervals (dt, rotation, |dv|, |dp|).")
@click.option("-o", "--out", "out_path", required=True, type=click.Path(dir_okay=False),
              callback=output_path("file"),
              help="Output .npz (format vio-preintegrated/1).")
@bag_source_options
def command(dataset, keyframes_path, rate_hz, bias_gyro, bias_acc, bias_from_groundtruth, config_path, overrides,
            summary, out_path, source):
    """Preintegrate DATASET's IMU between consecutive keyframes (Forster et al. 2017).

    Writes dR, dv, dp, their 9x9 covariance [dphi, dv, dp] and the bias Jacobians per interval.
    Noise densities come from the IMU's calibration unless configs/imu.yaml or --set override them.
    """
    from vio_cli.pipeline.preintegrate import KeyframeSchedule, run_preintegrate

    if (keyframes_path is None) == (rate_hz is None):
        raise click.UsageError("give exactly one of --keyframes or --rate")
    if bias_from_groundtruth and (bias_gyro is not None or bias_acc is not None):
        raise click.UsageError("--bias-from-groundtruth cannot be combined with --bias-gyro/--bias-acc")
    bg = parse_vector3(bias_gyro, "--bias-gyro", GYRO_BIAS_RAD_S) or (0.0, 0.0, 0.0)
    ba = parse_vector3(bias_acc, "--bias-acc", ACC_BIAS_M_S2) or (0.0, 0.0, 0.0)
    schedule = KeyframeSchedule(file=None if keyframes_path is None else Path(keyframes_path), rate_hz=rate_hz)
    with ProgressBars(console) as bars:
        cfg = load_config(ImuConfig, config_path, overrides)
        run = run_preintegrate(open_source(dataset, source), out_path, cfg, schedule, bias_gyro=bg, bias_acc=ba,
                               bias_from_groundtruth=bias_from_groundtruth, hooks=bars.hooks)
    if summary:
        console.print(intervals_table(run.preintegrated))
    console.print(run.describe())
