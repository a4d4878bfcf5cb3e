"""`vio track`: gyro-aided KLT front end on an ASL folder -> tracks.csv + frontend_stats.csv."""

from __future__ import annotations

from pathlib import Path

import click
import cv2
from rich.text import Text
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from vio_cli.cli.common import config_option, console, set_option
from vio_cli.config import load_config
from vio_cli.frontend.config import FrontendConfig
from vio_cli.frontend.debug import TrackDrawer
from vio_cli.frontend.tracker import format_stats, track_dataset
from vio_cli.io.atomic import atomic_output, atomic_write_text
from vio_cli.io.errors import InputError
from vio_cli.io.tracks import write_tracks


@click.command("track")
@click.argument("dataset", type=click.Path(file_okay=False))
@click.option("-o", "--out", "out_path", required=True, type=click.Path(dir_okay=False),
              help="tracks.csv to write (frontend_stats.csv is written beside it).")
@config_option
@set_option
@click.option("--debug-images", "debug_dir", type=click.Path(file_okay=False), default=None,
              help="Write every frame with its tracks drawn into this folder.")
@click.option("--on-bad-image", type=click.Choice(["stop", "skip"]), default=None,
              help="A missing or unreadable image: stop with an error, or skip it with a warning "
                   "(default: image.on_bad_image of the config, 'stop').")
def command(dataset, out_path, config_path, overrides, debug_dir, on_bad_image):
    """Track features through DATASET's cam0 images with the imu0 gyro; write keyframe observations.

    Output tracks.csv: header timestamp_ns,feature_id,u,v -- undistorted pixels of cam0, keyframe
    rows only, feature ids stable along each track. frontend_stats.csv: per frame
    timestamp_ns,tracked,new,rejected,is_keyframe,time_ms (processing time, decoding excluded).
    """
    overrides = tuple(overrides) + ((f"image.on_bad_image={on_bad_image}",) if on_bad_image else ())
    cfg = load_config(FrontendConfig, config_path, overrides)
    out_path = Path(out_path)
    stats_path = out_path.with_name("frontend_stats.csv")
    drawer = TrackDrawer() if debug_dir else None
    warnings: list[str] = []

    progress = Progress(TextColumn("tracking"), BarColumn(), MofNCompleteColumn(),
                        TextColumn("{task.fields[fps]:6.0f} frames/s"), TextColumn("{task.fields[alive]:4d} tracks"),
                        TimeElapsedColumn(), console=console, transient=False)
    task = progress.add_task("track", total=None, fps=0.0, alive=0)

    def warn(message: str) -> None:
        warnings.append(message)
        progress.console.print(Text.assemble(("warning: ", "yellow"), message), soft_wrap=True)

    def on_start(n_frames: int) -> None:
        progress.update(task, total=n_frames)

    def on_frame(report) -> None:
        elapsed = progress.tasks[0].elapsed or 0.0
        done = progress.tasks[0].completed + 1
        progress.update(task, advance=1, alive=len(report.feature_id), fps=done / elapsed if elapsed > 0 else 0.0)
        if drawer is not None:
            image = drawer.draw(report, cfg.image.downscale)
            with atomic_output(Path(debug_dir) / f"{report.t_ns}.png", suffix=".png") as tmp:
                if not cv2.imwrite(str(tmp), image):
                    raise InputError(debug_dir, "cannot write debug images here")

    with progress:
        result = track_dataset(dataset, cfg, on_frame=on_frame, warn=warn, on_start=on_start)
    if len(result.tracks) == 0:
        raise InputError(dataset, "no feature track spans two keyframes (too few frames or no texture?)")
    write_tracks(out_path, result.tracks)
    atomic_write_text(stats_path, format_stats(result.stats))
    s = result.stats
    lengths = result.track_lengths()
    console.print(f"vio track: {len(s)} frames, {int(s.is_keyframe.sum())} keyframes, {len(lengths)} tracks "
                  f"(median {int(sorted(lengths)[len(lengths) // 2])} keyframes long), {len(result.tracks)} rows "
                  f"-> {out_path}; {s.time_ms.mean():.2f} ms/frame processing + {s.decode_ms.mean():.2f} ms "
                  f"decoding; stats -> {stats_path}"
                  + (f"; {len(warnings)} warnings" if warnings else ""), soft_wrap=True, highlight=False)
