"""Still periods in an IMU recording: where the sensor stands, its gyro mean is the gyro bias
and its accelerometer mean is the gravity direction (used by `vio optimize --init static` and
by the front end's gyro prediction).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.geometry import so3
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import ImuSamples


@dataclass(frozen=True)
class StaticInitConfig:
    """The still period around a time, detected from the IMU.

    Rotor vibration makes the per-sample spread large even when the vehicle stands still
    (EuRoC V1_01: accelerometer std up to 1.3 m/s^2 per 0.5 s), so stillness is judged on the
    *means* of sliding windows: they must stay within these bounds of the reference window.
    """

    window_s: float = 0.5  # sliding window length (windows overlap by half)
    max_acc_mean_change: float = 0.15  # m/s^2
    max_gyro_mean_change: float = 0.02  # rad/s
    max_gyro_bias: float = 0.2  # rad/s, a larger mean rate is rotation, not bias
    min_duration_s: float = 1.0  # a still period shorter than this is not enough

    def validate(self) -> None:
        for k, v in self.__dict__.items():
            if not v > 0:
                raise ValueError(k, f"must be positive, got {v}")


def still_period(imu: ImuSamples, t_ns: int, cfg: StaticInitConfig, path: str | Path | None = None
                 ) -> tuple[int, int]:
    """Sample range [i0, i1) of the still period that contains t_ns; InputError when there is none."""
    if len(imu) < 2 or t_ns < imu.t_ns[0] or t_ns > imu.t_ns[-1]:
        raise InputError(path, f"IMU samples do not cover t = {t_ns} ns")
    t = imu.t_ns
    rate = (len(t) - 1) / ((t[-1] - t[0]) * 1e-9)
    n = max(2, int(round(cfg.window_s * rate)))
    step = max(1, n // 2)
    if len(t) < n:
        raise InputError(path, f"only {len(t)} IMU samples, fewer than one {cfg.window_s} s window")
    starts = np.arange(0, len(t) - n + 1, step)
    cs_a = np.vstack([np.zeros(3), np.cumsum(imu.acc, axis=0)])
    cs_g = np.vstack([np.zeros(3), np.cumsum(imu.gyro, axis=0)])
    mean_a = (cs_a[starts + n] - cs_a[starts]) / n
    mean_g = (cs_g[starts + n] - cs_g[starts]) / n
    ref = int(np.clip(np.searchsorted(t[starts], t_ns, side="right") - 1, 0, len(starts) - 1))
    still = ((np.linalg.norm(mean_a - mean_a[ref], axis=1) <= cfg.max_acc_mean_change)
             & (np.linalg.norm(mean_g - mean_g[ref], axis=1) <= cfg.max_gyro_mean_change)
             & (np.linalg.norm(mean_g, axis=1) <= cfg.max_gyro_bias))
    lo = ref
    while lo > 0 and still[lo - 1]:
        lo -= 1
    hi = ref
    while hi + 1 < len(starts) and still[hi + 1]:
        hi += 1
    i0, i1 = int(starts[lo]), int(starts[hi] + n)
    duration = (t[i1 - 1] - t[i0]) * 1e-9
    if duration < cfg.min_duration_s or np.linalg.norm(mean_g[ref]) > cfg.max_gyro_bias:
        raise InputError(path, f"still for {duration:.2f} s < {cfg.min_duration_s} s around t = {t_ns} ns")
    return i0, i1


def gravity_aligned_rotation(acc_mean: np.ndarray) -> np.ndarray:
    """R_WB with R_WB a = |a| e_z (a still accelerometer measures -g, i.e. 'up', eq. 28), taking
    the smallest such rotation: roll and pitch from gravity; the yaw it implies is arbitrary
    (unobservable), and a prior fixes it."""
    a = np.asarray(acc_mean, float) / np.linalg.norm(acc_mean)
    ez = np.array([0.0, 0.0, 1.0])
    axis = np.cross(a, ez)
    s, c = np.linalg.norm(axis), float(a @ ez)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return so3.exp(axis / s * np.arctan2(s, c))
