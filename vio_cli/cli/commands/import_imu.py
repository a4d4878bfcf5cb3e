"""`vio import-imu`: an IMU file with two interleaved streams (as phone apps write them) -> one
EuRoC imu0 data.csv."""

from __future__ import annotations

import click

from vio_cli.cli.common import InputPath, config_number, console, output_path
from vio_cli.cli.progress import ProgressBars
from vio_cli.imu.config import ImuConfig


@click.command("import-imu")
@click.argument("imu_csv", type=InputPath(dir_okay=False))
@click.option("-o", "--out", "out_path", required=True, type=click.Path(dir_okay=False),
              callback=output_path("file"),
              help="The imu0 data.csv to write (EuRoC columns, time order).")
@click.option("--keep", type=click.Choice(["with-gravity", "gravity-removed"]), default="with-gravity",
              show_default=True,
              help="The stream to keep: the raw accelerometer (|a| about g; what preintegration needs) or the "
                   "phone's gravity-removed 'linear acceleration' (|a| about 0).")
@click.option("--gravity", type=config_number(ImuConfig, "gravity"), default=9.81, show_default=True,
              help="Gravity [m/s^2]; rows with |a| above half of it are the with-gravity stream.")
def command(imu_csv, out_path, keep, gravity):
    """Split IMU_CSV's rows into its two streams by |a| and write one of them.

    Phone apps often log the raw accelerometer and the gravity-removed one into one file, each in time
    order but interleaved, so that the file's timestamps go backwards (which every other command refuses).
    Each stream must be in time order by itself; the counts, rates and median |a| of both are printed.
    """
    from vio_cli.pipeline.import_imu import import_imu

    with ProgressBars(console):  # the warnings about the input, printed before the summary
        result = import_imu(imu_csv, out_path, keep, gravity)
    console.print(f"vio import-imu: {result.describe()}", soft_wrap=True, highlight=False)
