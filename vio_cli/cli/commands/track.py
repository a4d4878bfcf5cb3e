"""`vio track`: gyro-aided KLT front end on a dataset -> tracks.csv + frontend_stats.csv."""

from __future__ import annotations

import click

from vio_cli.cli.common import (
    InputPath,
    bag_source_options,
    choices,
    config_option,
    console,
    open_source,
    output_path,
    set_option,
)
from vio_cli.cli.progress import ProgressBars
from vio_cli.config import load_config
from vio_cli.frontend.config import FrontendConfig, ImageConfig


@click.command("track")
@click.argument("dataset", type=InputPath())  # an ASL folder or a ROS bag (file or ROS 2 folder)
@click.option("-o", "--out", "out_path", required=True, type=click.Path(dir_okay=False),
              callback=output_path("file"),
              help="tracks.csv to write (frontend_stats.csv and frontend_timing.csv are written beside it).")
@config_option
@set_option
@click.option("--debug-images", "debug_dir", type=click.Path(file_okay=False), default=None,
              callback=output_path("folder"),
              help="Write every frame with its tracks drawn into this folder.")
@click.option("--on-bad-image", type=click.Choice(choices(ImageConfig, "on_bad_image")), default=None,
              help="A missing or unreadable image: stop with an error, or skip it with a warning "
                   "(default: image.on_bad_image of the config, 'stop').")
@bag_source_options
def command(dataset, out_path, config_path, overrides, debug_dir, on_bad_image, source):
    """Track features through DATASET's cam0 images with the imu0 gyro; write keyframe observations.

    Output tracks.csv: header timestamp_ns,feature_id,u,v -- undistorted pixels of cam0, keyframe
    rows only, feature ids stable along each track. frontend_stats.csv: per frame
    timestamp_ns,tracked,new,rejected,is_keyframe,repeated; frontend_timing.csv: timestamp_ns,time_ms
    (processing time, decoding excluded). The three are replaced together.
    """
    from vio_cli.pipeline.track import run_track

    overrides = tuple(overrides) + ((f"image.on_bad_image={on_bad_image}",) if on_bad_image else ())
    with ProgressBars(console) as bars:
        cfg = load_config(FrontendConfig, config_path, overrides)
        run = run_track(open_source(dataset, source), out_path, cfg, debug_dir=debug_dir, hooks=bars.hooks)
    console.print(f"vio track: {run.describe()}", soft_wrap=True, highlight=False)
