"""The first keyframe's state: from the ground truth (studies) or from a still period (--init static).

A moving start without ground truth cannot be initialised (velocity and gravity direction
are then entangled) until a visual-inertial initialiser exists; it is an InputError.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.backend.config import StaticInitConfig
from vio_cli.geometry import so3
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import GroundTruth, ImuSamples


@dataclass(frozen=True)
class InitialState:
    t_ns: int
    R: np.ndarray  # (3,3) R_WB
    p: np.ndarray
    v: np.ndarray
    bias_gyro: np.ndarray
    bias_acc: np.ndarray
    source: str  # "groundtruth" | "static"
    still_from_ns: int | None = None  # the still period used (static only)
    still_to_ns: int | None = None


def groundtruth_state(gt: GroundTruth, t_ns: int, path: str | Path | None = None) -> InitialState:
    """The ground truth (body = IMU frame) interpolated at t_ns: linear in p, v, biases and
    geodesic in rotation (R_a Exp(s Log(R_a^T R_b)))."""
    if len(gt) == 0 or t_ns < gt.t_ns[0] or t_ns > gt.t_ns[-1]:
        raise InputError(path, f"ground truth does not cover the first keyframe (t = {t_ns} ns)")
    b = int(np.searchsorted(gt.t_ns, t_ns, side="left"))
    if gt.t_ns[b] == t_ns:
        a, s = b, 0.0
    else:
        a = b - 1
        s = (t_ns - gt.t_ns[a]) / float(gt.t_ns[b] - gt.t_ns[a])
    Rs = gt.R
    R = Rs[a] @ so3.exp(s * so3.log(Rs[a].T @ Rs[b]))

    def lerp(x):
        return (1 - s) * x[a] + s * x[b]

    return InitialState(int(t_ns), R, lerp(gt.p), lerp(gt.v), lerp(gt.bg), lerp(gt.ba), "groundtruth")


def gravity_aligned_rotation(acc_mean: np.ndarray) -> np.ndarray:
    """R_WB with R_WB a = |a| e_z (a still accelerometer measures -g, i.e. 'up', eq. 27), taking
    the smallest such rotation: roll and pitch from gravity; the yaw it implies is arbitrary
    (unobservable), and the prior fixes it."""
    a = np.asarray(acc_mean, float) / np.linalg.norm(acc_mean)
    ez = np.array([0.0, 0.0, 1.0])
    axis = np.cross(a, ez)
    s, c = np.linalg.norm(axis), float(a @ ez)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return so3.exp(axis / s * np.arctan2(s, c))


def static_state(imu: ImuSamples, t_ns: int, cfg: StaticInitConfig, path: str | Path | None = None) -> InitialState:
    """Roll, pitch and gyro bias from the still period around t_ns; yaw, position, velocity 0.

    The accelerometer bias is left at 0: at rest it is indistinguishable from a tilt.
    """
    if len(imu) < 2 or t_ns < imu.t_ns[0] or t_ns > imu.t_ns[-1]:
        raise InputError(path, f"IMU samples do not cover the first keyframe (t = {t_ns} ns)")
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
    i0, i1 = starts[lo], starts[hi] + n  # samples [i0, i1)
    duration = (t[i1 - 1] - t[i0]) * 1e-9
    if duration < cfg.min_duration_s or np.linalg.norm(mean_g[ref]) > cfg.max_gyro_bias:
        raise InputError(path, f"--init static: the IMU is not still at the first keyframe (t = {t_ns} ns; "
                               f"still for {duration:.2f} s < {cfg.min_duration_s} s); a moving start needs "
                               f"--init groundtruth (no visual-inertial initialiser yet)")
    acc_mean = imu.acc[i0:i1].mean(axis=0)
    return InitialState(int(t_ns), gravity_aligned_rotation(acc_mean), np.zeros(3), np.zeros(3),
                        imu.gyro[i0:i1].mean(axis=0), np.zeros(3), "static", int(t[i0]), int(t[i1 - 1]))
