"""`vio calibrate`: camera-IMU rotation and time offset from natural features -> corrected cam0/sensor.yaml."""

from __future__ import annotations

from pathlib import Path

import click

from vio_cli.cli.common import InputPath, config_option, console, output_path, set_option
from vio_cli.cli.progress import ProgressBars
from vio_cli.config import load_config


@click.command("calibrate")
@click.argument("dataset", type=InputPath())  # an ASL folder or a ROS bag (file or ROS 2 folder)
@click.option("-o", "--out", "out_path", type=click.Path(dir_okay=False), default=None,
              callback=output_path("file"),
              help="Write the corrected cam0 sensor.yaml here (default: print it on stdout).")
@config_option
@set_option
def command(dataset, out_path, config_path, overrides):
    """Estimate cam0's rotation in the IMU frame (R_BC) and the camera-IMU time offset from DATASET.

    Tracks features through cam0 (no gyro prediction), takes the camera rotation between frame pairs
    (repeated frames dropped), and aligns it with the integrated imu0 gyro over a grid of time offsets
    refined to sub-millisecond (hand-eye rotation, Gauss-Newton on SO(3) with robust weights). Prints
    R_BC, the offset (t_imu = t_cam + offset) with their 1-sigma, the pairs used and the residual on
    stderr, and the corrected sensor.yaml (T_BS rotation replaced, translation kept, time_offset_s
    added) on stdout or into OUT. Refuses (exit 2) when the motion does not turn about enough axes.
    """
    from vio_cli.calibration.config import CalibrateConfig
    from vio_cli.io.atomic import atomic_write_text, check_output_dir, dataset_files, refuse_writing_over_inputs
    from vio_cli.io.dataset import open_dataset
    from vio_cli.pipeline.calibrate import calibrate_dataset, corrected_sensor_yaml

    with ProgressBars(console) as bars:
        cfg = load_config(CalibrateConfig, config_path, overrides)
        if out_path is not None:
            check_output_dir(Path(out_path).parent)
        ds = open_dataset(dataset)
        if out_path is not None:  # e.g. the dataset's own cam0/sensor.yaml: the calibration it was read with stays
            refuse_writing_over_inputs([out_path], dataset_files(ds))
        run = calibrate_dataset(ds, cfg, hooks=bars.hooks)
    for line in run.summary_lines():
        console.print(f"vio calibrate: {line}", soft_wrap=True, highlight=False)
    text = corrected_sensor_yaml(run, ds.file("camera_sensor"))
    if out_path is None:
        click.echo(text, nl=False)
    else:
        atomic_write_text(out_path, text)
        console.print(f"vio calibrate: corrected sensor.yaml -> {out_path}", soft_wrap=True, highlight=False)
