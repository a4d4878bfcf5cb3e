"""The IMU preintegration stage on files: a dataset's IMU and the keyframe times in, a
vio-preintegrated/1 .npz out (`vio preintegrate`, and `vio run`'s second stage)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.data import Dataset, Preintegrated, interpolate_groundtruth
from vio_cli.geometry.rigid import gravity_vector
from vio_cli.imu.config import ImuConfig
from vio_cli.imu.preintegration import consecutive_intervals, keyframe_times_at_rate, preintegrate_intervals
from vio_cli.io.atomic import dataset_files, refuse_writing_over_inputs
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import InputError
from vio_cli.io.preintegrated import save_preintegrated
from vio_cli.io.tracks import read_keyframe_times
from vio_cli.pipeline.hooks import SILENT, Hooks

# show progress from this many intervals on (below, the integration takes well under a second)
PROGRESS_MIN_INTERVALS = 20000


@dataclass(frozen=True)
class KeyframeSchedule:
    """Where the keyframes come from: a file (a tracks.csv or one ns timestamp per line) or a rate."""

    file: Path | None = None
    rate_hz: float | None = None

    def __post_init__(self):
        if (self.file is None) == (self.rate_hz is None):
            raise ValueError("give exactly one of a keyframe file or a rate")

    def times(self, imu, groundtruth=None, imu_file: str | Path | None = None) -> tuple[np.ndarray, str]:
        """The keyframe times and where they came from (for messages). At a rate, the keyframes
        cover the IMU span (and the ground truth's, when given). A problem of the IMU data (too short, a gap
        longer than a keyframe interval) names `imu_file`, not the rate."""
        if self.file is not None:
            return read_keyframe_times(self.file), str(self.file)
        source = f"--rate {self.rate_hz:g}"
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError(source, "the rate must be a positive number")
        imu_source = imu_file if imu_file is not None else "the IMU"
        if len(imu) > 2:
            dt = np.diff(imu.t_ns)
            median_hz = 1e9 / float(np.median(dt))
            if self.rate_hz > median_hz:
                raise InputError(source, f"{self.rate_hz:g} Hz is faster than the IMU ({median_hz:.0f} Hz): keyframe "
                                         f"intervals would hold no IMU sample")
        span = (None, None) if groundtruth is None else (groundtruth.t_ns[0], groundtruth.t_ns[-1])
        times = keyframe_times_at_rate(imu, self.rate_hz, *span)
        if len(times) < 2:
            if groundtruth is None:
                what = f"spans {(int(imu.t_ns[-1]) - int(imu.t_ns[0])) * 1e-9:.4g} s ({len(imu)} samples)"
            else:
                overlap = (min(int(imu.t_ns[-1]), int(span[1])) - max(int(imu.t_ns[0]), int(span[0]))) * 1e-9
                what = f"and the ground truth overlap for {max(overlap, 0.0):.4g} s"
            raise InputError(imu_source, f"the IMU {what}: fewer than 2 keyframes at {source}")
        return times, source


def refuse_intervals_in_gaps(imu, t_i: np.ndarray, t_j: np.ndarray, imu_file, source: str) -> None:
    """A keyframe interval with no IMU sample inside, in a gap of over ten sample periods (a dropout, not
    keyframes between two samples): its preintegration would hold one sample over the whole gap."""
    t = imu.t_ns
    if len(t) < 3:
        return
    inside = np.searchsorted(t, t_j, "left") - np.searchsorted(t, t_i, "right")
    after = np.clip(np.searchsorted(t, t_i, "right"), 1, len(t) - 1)
    gap = t[after] - t[after - 1]
    bad = (inside == 0) & (gap > 10 * np.median(np.diff(t)))
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(imu_file, f"a gap of {gap[k] * 1e-9:.4g} s between samples {after[k]} and {after[k] + 1} "
                                   f"(at {int(t[after[k] - 1])} ns) holds keyframe interval {k} of {source} "
                                   f"({int(t_i[k])} to {int(t_j[k])} ns) without a sample")


def groundtruth_biases(dataset: Dataset, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ground truth's gyro and accelerometer bias at the times t_ns (K,3 each)."""
    gt = dataset.groundtruth()
    covered = gt.covers(t_ns)
    if not covered.all():
        bad = int(t_ns[np.argmax(~covered)])
        raise InputError(dataset.file("groundtruth"), f"keyframe time {bad} ns is outside the ground-truth span "
                                                      f"[{int(gt.t_ns[0])}, {int(gt.t_ns[-1])}] ns")
    at = interpolate_groundtruth(gt, t_ns)
    return at.bg, at.ba


@dataclass(frozen=True)
class PreintegrateRun:
    preintegrated: Preintegrated
    out_path: Path

    def describe(self) -> str:
        pre = self.preintegrated
        return (f"preintegrated {len(pre)} intervals ({int(pre.num_samples.sum() - len(pre))} IMU steps, "
                f"{pre.dt.sum():.2f} s) -> {self.out_path}")


def run_preintegrate(dataset: str | Path, out_path: str | Path, config: ImuConfig, keyframes: KeyframeSchedule, *,
                     bias_gyro=(0.0, 0.0, 0.0), bias_acc=(0.0, 0.0, 0.0), bias_from_groundtruth: bool = False,
                     hooks: Hooks = SILENT) -> PreintegrateRun:
    """Preintegrate the IMU of DATASET between consecutive keyframes, linearised about the bias given
    (the back end corrects it to first order, eq. 44) or the ground truth's at each t_i (studies);
    the noise densities are the IMU calibration's unless `config` overrides them."""
    ds = open_dataset(dataset)
    refuse_writing_over_inputs([out_path], [*dataset_files(ds), keyframes.file])
    noise = config.resolve(ds.imu_sensor())
    imu = ds.imu()
    gt = ds.groundtruth() if bias_from_groundtruth else None
    times, source = keyframes.times(imu, gt, ds.file("imu"))
    t_i, t_j = consecutive_intervals(times)
    refuse_intervals_in_gaps(imu, t_i, t_j, ds.file("imu"), source)
    if bias_from_groundtruth:
        bias_gyro, bias_acc = groundtruth_biases(ds, t_i)
    progress = None
    if len(t_i) >= PROGRESS_MIN_INTERVALS:
        done = 0
        hooks.progress("preintegrating", 0, len(t_i), "")

        def progress(n: int) -> None:
            nonlocal done
            done += n
            hooks.progress("preintegrating", done, len(t_i), "")
    pre = preintegrate_intervals(imu, t_i, t_j, bias_gyro, bias_acc, noise, gravity_vector(config.gravity),
                                 times_source=source, progress=progress)
    save_preintegrated(out_path, pre)
    return PreintegrateRun(pre, Path(out_path))
