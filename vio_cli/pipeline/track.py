"""The front-end stage on files: a dataset's camera images and IMU in, tracks.csv, frontend_stats.csv and
frontend_timing.csv out, as one set (`vio track`, and `vio run`'s first stage)."""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from vio_cli.data import Dataset
from vio_cli.frontend.config import FrontendConfig
from vio_cli.frontend.tracker import FrameReport, TrackingResult, debias_gyro, track_sequence
from vio_cli.geometry.camera import CameraModel
from vio_cli.io.atomic import atomic_write_texts, dataset_files, refuse_writing_over_inputs
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import InputError
from vio_cli.io.frontend_stats import (
    format_frontend_stats,
    format_frontend_timing,
    stats_path_beside,
    timing_path_beside,
)
from vio_cli.io.images import iter_frames, list_frames, write_image
from vio_cli.io.tracks import format_tracks
from vio_cli.pipeline.hooks import SILENT, Hooks


def track_dataset(dataset: Dataset | str | Path, config: FrontendConfig, record_all_frames: bool = False,
                  on_frame: Callable[[FrameReport], None] | None = None, warn: Callable[[str], None] | None = None,
                  on_start: Callable[[int], None] | None = None) -> TrackingResult:
    """The front end on a dataset's cam0 images and imu0 gyro (in memory; nothing is written).
    on_start(n) is called with the number of frames before the first one is tracked."""
    if isinstance(dataset, (str, Path)):
        dataset = open_dataset(dataset)
    sensor = dataset.camera_sensor()
    camera = CameraModel.from_sensor(sensor)
    imu = dataset.imu()
    policy = config.image.on_bad_image
    frame_list = list_frames(dataset.camera_frames(), config.image.stride, policy, warn)
    if on_start is not None:
        on_start(len(frame_list))
    groundtruth = None
    if config.tracking.gyro_bias_source == "groundtruth":
        if not dataset.has_groundtruth():
            raise InputError(dataset.file("groundtruth"), "tracking.gyro_bias_source is 'groundtruth' but the "
                                                          "dataset has no ground truth")
        groundtruth = dataset.groundtruth()
    imu, bias = debias_gyro(imu, config, groundtruth, warn)
    frames = iter_frames(frame_list, sensor.resolution, policy, warn)
    result = track_sequence(frames, camera, config, R_BC=sensor.T_BS[:3, :3], imu=imu,
                            frame_times_ns=frame_list.t_ns, record_all_frames=record_all_frames, on_frame=on_frame,
                            warn=warn)
    return dataclasses.replace(result, gyro_bias=bias)


@dataclass(frozen=True)
class TrackRun:
    result: TrackingResult
    tracks_path: Path
    stats_path: Path
    warnings: tuple[str, ...]

    def describe(self) -> str:
        s = self.result.stats
        lengths = self.result.track_lengths()
        return (f"{len(s)} frames, {int(s.is_keyframe.sum())} keyframes, {len(lengths)} tracks "
                f"(median {np.median(lengths):g} keyframes long), {len(self.result.tracks)} rows "
                f"-> {self.tracks_path}; "
                f"{s.time_ms.mean():.2f} ms/frame processing + {s.decode_ms.mean():.2f} ms decoding; "
                f"stats -> {self.stats_path}" + (f"; {len(self.warnings)} warnings" if self.warnings else ""))


def run_track(dataset: str | Path, out_path: str | Path, config: FrontendConfig, *, debug_dir: str | Path | None = None,
              hooks: Hooks = SILENT) -> TrackRun:
    """Track DATASET's frames and write tracks.csv at out_path, frontend_stats.csv and frontend_timing.csv
    beside it (all three or none: an interrupt leaves the old set or the new one); with
    debug_dir, every frame with its tracks drawn as PNGs there."""
    out_path = Path(out_path)
    opened = open_dataset(dataset) if isinstance(dataset, (str, Path)) else dataset
    refuse_writing_over_inputs([out_path, stats_path_beside(out_path), timing_path_beside(out_path)],
                               dataset_files(opened))
    dataset = opened
    if debug_dir is not None:  # its PNGs are named as a recording's images (<t_ns>.png): never among them
        root, debug = (os.path.realpath(os.path.abspath(p)) for p in (opened.root, debug_dir))
        if debug == root or debug.startswith(root.rstrip(os.sep) + os.sep):
            raise InputError(debug_dir, f"is inside the dataset {opened.root}; write the debug images elsewhere")
    warnings: list[str] = []
    drawer = None
    if debug_dir is not None:
        from vio_cli.frontend.debug import TrackDrawer

        drawer = TrackDrawer()
    started = time.perf_counter()
    total, done = 0, 0

    def warn(message: str) -> None:
        warnings.append(message)
        hooks.warn(message)

    def on_start(n_frames: int) -> None:
        nonlocal total
        total = n_frames
        hooks.progress("tracking", 0, n_frames, "")

    def on_frame(report: FrameReport) -> None:
        nonlocal done
        done += 1
        rate = done / max(time.perf_counter() - started, 1e-9)
        hooks.progress("tracking", done, total, f"{rate:6.0f} frames/s {len(report.feature_id):4d} tracks")
        if drawer is not None:
            write_image(Path(debug_dir) / f"{report.t_ns}.png", drawer.draw(report, config.image.downscale))

    result = track_dataset(dataset, config, on_frame=on_frame, warn=warn, on_start=on_start)
    if len(result.tracks) == 0:
        raise InputError(dataset, "no feature track spans two keyframes (too few frames or no texture?)")
    stats_path = stats_path_beside(out_path)
    atomic_write_texts({out_path: format_tracks(result.tracks), stats_path: format_frontend_stats(result.stats),
                        timing_path_beside(out_path): format_frontend_timing(result.stats)})
    return TrackRun(result, out_path, stats_path, tuple(warnings))
