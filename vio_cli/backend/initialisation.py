"""The first keyframe's state: from the ground truth (studies) or from a still period (--init static).

A moving start without ground truth cannot be initialised (velocity and gravity direction
are then entangled) until a visual-inertial initialiser exists; it is an InputError.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.data import GroundTruth, ImuSamples, interpolate_groundtruth
from vio_cli.geometry.rigid import gravity_aligned_rotation
from vio_cli.imu.config import StaticInitConfig
from vio_cli.imu.still import still_period
from vio_cli.io.errors import InputError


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
    at = interpolate_groundtruth(gt, [t_ns])
    return InitialState(int(t_ns), at.R[0], at.p[0], at.v[0], at.bg[0], at.ba[0], "groundtruth")


def static_state(imu: ImuSamples, t_ns: int, cfg: StaticInitConfig, path: str | Path | None = None) -> InitialState:
    """Roll, pitch and gyro bias from the still period around t_ns; yaw, position, velocity 0.

    The accelerometer bias is left at 0: at rest it is indistinguishable from a tilt.
    """
    try:
        i0, i1 = still_period(imu, t_ns, cfg, path)
    except InputError as exc:
        raise InputError(path, f"--init static: the IMU is not still at the first keyframe (t = {t_ns} ns): "
                               f"{exc.problem}; a moving start needs --init groundtruth (no visual-inertial "
                               f"initialiser yet)") from None
    t = imu.t_ns
    acc_mean = imu.acc[i0:i1].mean(axis=0)
    return InitialState(int(t_ns), gravity_aligned_rotation(acc_mean), np.zeros(3), np.zeros(3),
                        imu.gyro[i0:i1].mean(axis=0), np.zeros(3), "static", int(t[i0]), int(t[i1 - 1]))
