"""The front-end stage on files: a dataset's camera images and IMU in, tracks.csv, frontend_stats.csv and
frontend_timing.csv out, as one set (`vio track`, and `vio run`'s first stage)."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from vio_cli.data import Dataset
from vio_cli.frontend.config import FrontendConfig
from vio_cli.frontend.gyro import debias_gyro
from vio_cli.frontend.tracker import FrameReport, TrackingResult, track_sequence
from vio_cli.geometry.camera import CameraModel
from vio_cli.io.atomic import atomic_output_dir, atomic_write_texts, dataset_files, refuse_writing_over_inputs
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import InputError, collect_input_warnings, warn_input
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
                  on_start: Callable[[int], None] | None = None,
                  on_keyframe: Callable[[int, np.ndarray, np.ndarray], None] | None = None) -> TrackingResult:
    """The front end on a dataset's cam0 images and imu0 gyro (in memory; nothing is written).
    on_start(n) is called with the number of frames before the first one is tracked; on_keyframe:
    tracker.track_sequence's."""
    if isinstance(dataset, (str, Path)):
        dataset = open_dataset(dataset)
    sensor = dataset.camera_sensor()
    camera = CameraModel.from_sensor(sensor)
    imu = dataset.imu()
    policy = config.image.on_bad_image
    frame_list = list_frames(dataset.camera_frames(), config.image.stride, policy, warn)
    check_frames_within_imu(frame_list.t_ns, imu, frame_list.data_csv, dataset.file("imu"), config.tracking.use_gyro)
    if on_start is not None:
        on_start(len(frame_list))
    groundtruth = None
    if config.tracking.gyro_bias_source == "groundtruth":
        if not dataset.has_groundtruth():
            raise InputError(dataset.file("groundtruth"), "tracking.gyro_bias_source is 'groundtruth' but the "
                                                          "dataset has no ground truth")
        groundtruth = dataset.groundtruth()
    def about(part: str):  # the library's warnings, as `FILE: problem`
        return None if warn is None else (lambda message: warn(f"{dataset.file(part)}: {message}"))

    imu, bias = debias_gyro(imu, config, groundtruth, about("imu"))
    # closed on an error too: the reader thread stops there
    with contextlib.closing(iter_frames(frame_list, sensor.resolution, policy, warn,
                                        config.image.read_ahead_frames)) as frames:
        result = track_sequence(frames, camera, config, R_BC=sensor.T_BS[:3, :3], imu=imu,
                                frame_times_ns=frame_list.t_ns, record_all_frames=record_all_frames,
                                on_frame=on_frame, warn=about("camera_sensor"), on_keyframe=on_keyframe)
    return dataclasses.replace(result, gyro_bias=bias)


def check_frames_within_imu(frame_t_ns: np.ndarray, imu, frames_file: Path, imu_file: Path, use_gyro: bool) -> None:
    """Frames outside the IMU's time span are tracked without the gyro's prediction. None inside: refused
    (the camera and the IMU do not share a clock: another unit, an offset), as is one inside (nothing to
    predict between); some outside: a warning."""
    t0, t1 = int(imu.t_ns[0]), int(imu.t_ns[-1])
    outside = (frame_t_ns < t0) | (frame_t_ns > t1)
    if not outside.any():
        return
    span = (f"the IMU's time span ({imu_file}: {t0 * 1e-9:.3f} to {t1 * 1e-9:.3f} s; frames "
            f"{int(frame_t_ns[0]) * 1e-9:.3f} to {int(frame_t_ns[-1]) * 1e-9:.3f} s)")
    if (~outside).sum() < 2 and use_gyro:
        raise InputError(frames_file, f"{int((~outside).sum())} of {len(frame_t_ns)} frames lie within {span}: do "
                                      f"the camera and the IMU share a clock? (tracking.use_gyro=false tracks "
                                      f"without the IMU)")
    warn_input(frames_file, f"{int(outside.sum())} of {len(frame_t_ns)} frames lie outside {span}; they are "
                            f"tracked without the gyro")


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


DEBUG_IMAGE_NAME = re.compile(r"\d+\.png")


def check_debug_dir(debug_dir: Path) -> None:
    """--debug-images DIR replaces DIR as a whole when the command succeeds: refused (before any work) when
    DIR holds anything but the frames of an earlier `vio track --debug-images` (<t_ns>.png files)."""
    if not debug_dir.exists():
        return
    if not debug_dir.is_dir():
        raise InputError(debug_dir, "exists and is not a folder")
    other = sorted(p.name for p in debug_dir.iterdir() if not (p.is_file() and DEBUG_IMAGE_NAME.fullmatch(p.name)))
    if other:
        raise InputError(debug_dir, f"holds {other[0]!r}, not a debug image of vio track: it would be replaced "
                                    f"as a whole; give a new or empty folder")


def run_track(dataset: str | Path, out_path: str | Path, config: FrontendConfig, *, debug_dir: str | Path | None = None,
              hooks: Hooks = SILENT, on_keyframe: Callable[[int, np.ndarray, np.ndarray], None] | None = None
              ) -> TrackRun:
    """Track DATASET's frames and write tracks.csv at out_path, frontend_stats.csv and frontend_timing.csv
    beside it (all three or none: an interrupt leaves the old set or the new one); with
    debug_dir, every frame with its tracks drawn as PNGs there, written into a staging folder that
    takes debug_dir's place only once the tracks are written (a failure leaves no folder behind);
    on_keyframe: tracker.track_sequence's."""
    out_path = Path(out_path)
    opened = open_dataset(dataset) if isinstance(dataset, (str, Path)) else dataset
    refuse_writing_over_inputs([out_path, stats_path_beside(out_path), timing_path_beside(out_path)],
                               dataset_files(opened))
    dataset = opened
    if debug_dir is not None:  # its PNGs are named as a recording's images (<t_ns>.png): never among them
        root, debug = (os.path.realpath(os.path.abspath(p)) for p in (opened.root, debug_dir))
        if debug == root or debug.startswith(root.rstrip(os.sep) + os.sep):
            raise InputError(debug_dir, f"is inside the dataset {opened.root}; write the debug images elsewhere")
        check_debug_dir(Path(debug_dir))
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
            write_image(debug_stage / f"{report.stats.t_ns}.png", drawer.draw(report, config.image.downscale))

    with contextlib.ExitStack() as stack:
        debug_stage = None if debug_dir is None else stack.enter_context(atomic_output_dir(debug_dir, replace=True))
        with collect_input_warnings() as found:  # the readers' warnings about the inputs, counted with the rest
            result = track_dataset(dataset, config, on_frame=on_frame, warn=warn, on_start=on_start,
                                   on_keyframe=on_keyframe)
        warnings += [w for w in found if w not in warnings]
        if len(result.tracks) == 0:
            raise InputError(dataset, "no feature track spans two keyframes (too few frames or no texture?)")
        stats_path = stats_path_beside(out_path)
        atomic_write_texts({out_path: format_tracks(result.tracks), stats_path: format_frontend_stats(result.stats),
                            timing_path_beside(out_path): format_frontend_timing(result.stats)})
    return TrackRun(result, out_path, stats_path, tuple(warnings))
