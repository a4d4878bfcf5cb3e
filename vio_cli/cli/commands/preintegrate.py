"""`vio preintegrate`: IMU preintegration between consecutive keyframes -> vio-preintegrated/1 .npz."""

from __future__ import annotations

import click
import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from vio_cli.cli.common import config_option, console, parse_vector3, set_option
from vio_cli.config import load_config
from vio_cli.geometry import so3
from vio_cli.imu.noise import ImuConfig
from vio_cli.imu.preintegrated import Preintegrated, save_preintegrated
from vio_cli.imu.preintegration import (bias_at_times, consecutive_intervals, keyframe_times_at_rate,
                                        preintegrate_intervals, read_keyframe_times)
from vio_cli.io.euroc import groundtruth_path, read_groundtruth, read_imu, read_imu_sensor

# show a progress bar from this many intervals on (below, the integration takes well under a second)
PROGRESS_MIN_INTERVALS = 20000


def summary_table(pre: Preintegrated) -> Table:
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


@click.command("preintegrate")
@click.argument("dataset", type=click.Path(file_okay=False))
@click.option("--keyframes", "keyframes_path", type=click.Path(dir_okay=False), default=None,
              help="Keyframe times: a tracks.csv (its distinct timestamps) or a file of integer ns timestamps, "
                   "one per line.")
@click.option("--rate", "rate_hz", type=float, default=None, help="Keyframes at a fixed rate [Hz] from the first IMU sample (with --bias-from-groundtruth: "
                   "over the span covered by both IMU and ground truth).")
@click.option("--bias-gyro", default=None, metavar="X,Y,Z", help="Gyroscope bias estimate [rad/s] (default 0,0,0).")
@click.option("--bias-acc", default=None, metavar="X,Y,Z", help="Accelerometer bias estimate [m/s^2] (default 0,0,0).")
@click.option("--bias-from-groundtruth", is_flag=True,
              help="Use the ground-truth bias at each t_i (mav0/state_groundtruth_estimate0/data.csv).")
@config_option
@set_option
@click.option("--summary", is_flag=True, help="Print a table of the intervals (dt, rotation, |dv|, |dp|).")
@click.option("-o", "--out", "out_path", required=True, type=click.Path(dir_okay=False),
              help="Output .npz (format vio-preintegrated/1).")
def command(dataset, keyframes_path, rate_hz, bias_gyro, bias_acc, bias_from_groundtruth, config_path, overrides,
            summary, out_path):
    """Preintegrate DATASET's IMU (a EuRoC ASL folder) between consecutive keyframes (Forster et al. 2017).

    Writes dR, dv, dp, their 9x9 covariance [dphi, dv, dp] and the bias Jacobians per interval.
    Noise densities come from mav0/imu0/sensor.yaml unless configs/imu.yaml or --set override them.
    """
    if (keyframes_path is None) == (rate_hz is None):
        raise click.UsageError("give exactly one of --keyframes or --rate")
    if rate_hz is not None and not (np.isfinite(rate_hz) and rate_hz > 0):
        raise click.BadParameter(f"must be a positive number, got {rate_hz}", param_hint="--rate")
    if bias_from_groundtruth and (bias_gyro is not None or bias_acc is not None):
        raise click.UsageError("--bias-from-groundtruth cannot be combined with --bias-gyro/--bias-acc")
    bg = parse_vector3(bias_gyro, "--bias-gyro")
    ba = parse_vector3(bias_acc, "--bias-acc")

    cfg = load_config(ImuConfig, config_path, overrides)
    sensor = read_imu_sensor(dataset)
    noise = cfg.resolve(sensor)
    imu = read_imu(dataset)
    if rate_hz is not None and len(imu) > 1:
        imu_rate = (len(imu) - 1) / ((imu.t_ns[-1] - imu.t_ns[0]) * 1e-9)
        if rate_hz > imu_rate:
            raise click.BadParameter(f"{rate_hz:g} Hz is faster than the IMU ({imu_rate:.0f} Hz): keyframe "
                                     f"intervals would hold no IMU sample", param_hint="--rate")
    gt = read_groundtruth(dataset) if bias_from_groundtruth else None
    if keyframes_path is not None:
        times, source = read_keyframe_times(keyframes_path), keyframes_path
    else:
        # with ground-truth biases, keyframes at the rate cover only the span both files have
        span = (None, None) if gt is None else (gt.t_ns[0], gt.t_ns[-1])
        times, source = keyframe_times_at_rate(imu, rate_hz, *span), f"--rate {rate_hz:g}"
        if len(times) < 2:
            raise click.BadParameter(f"{rate_hz:g} Hz gives fewer than 2 keyframes over the IMU span",
                                     param_hint="--rate")
    t_i, t_j = consecutive_intervals(times)
    if gt is not None:
        bg, ba = bias_at_times(gt, t_i, source=groundtruth_path(dataset))
    else:
        bg = np.zeros(3) if bg is None else bg
        ba = np.zeros(3) if ba is None else ba
    gravity = np.array([0.0, 0.0, -cfg.gravity])

    if len(t_i) >= PROGRESS_MIN_INTERVALS:
        with Progress(TextColumn("preintegrating"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                      console=console, transient=True) as bar:
            task = bar.add_task("preintegrate", total=len(t_i))
            pre = preintegrate_intervals(imu, t_i, t_j, bg, ba, noise, gravity, times_source=source,
                                         progress=lambda n: bar.advance(task, n))
    else:
        pre = preintegrate_intervals(imu, t_i, t_j, bg, ba, noise, gravity, times_source=source)
    save_preintegrated(out_path, pre)

    if summary:
        console.print(summary_table(pre))
    console.print(f"preintegrated {len(pre)} intervals ({int(pre.num_samples.sum() - len(pre))} IMU steps, "
                  f"{pre.dt.sum():.2f} s) -> {out_path}")
