"""--init static: roll, pitch and the gyro bias from the still period around the first keyframe (every
EuRoC sequence starts so); yaw, position and velocity 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vio_cli.backend.init.context import InitContext
from vio_cli.backend.init.state import InitialState
from vio_cli.data import ImuSamples
from vio_cli.geometry.rigid import gravity_aligned_rotation
from vio_cli.imu.config import StaticInitConfig
from vio_cli.imu.still import NotStill, StillPeriod, still_period
from vio_cli.io.errors import InputError

NEEDS = ("imu",)

# roll and pitch sigma (world axes) of the prior when the first state comes from a still period: the
# accelerometer bias, kept at 0 there, tilts the measured gravity by |b_a,horizontal| / g, which a still
# IMU cannot tell from a tilt (0.4 deg on EuRoC V1_02). Held at the prior's 1 mrad instead, a real IMU's
# bias has nowhere to go (benchmarks/bench_init.py, EuRoC V1_02 with synthetic tracks)
STATIC_TILT_SIGMA = 0.02  # rad


def initial_state(context: InitContext) -> InitialState:
    from vio_cli.backend.factors import PRIOR_POSITION_SIGMA, PRIOR_ROTATION_SIGMA  # GTSAM: only when it runs

    return state_at(context.imu, context.t_ns, context.cfg.static_init, context.dataset.file("imu"),
                    (STATIC_TILT_SIGMA, min(PRIOR_ROTATION_SIGMA), PRIOR_POSITION_SIGMA))


def still_gyro_bias(imu: ImuSamples, period: StillPeriod) -> np.ndarray:
    """The gyro bias a still period measures: its mean rate (the platform does not turn)."""
    return imu.gyro[period.i0:period.i1].mean(axis=0)


def state_at(imu: ImuSamples, t_ns: int, cfg: StaticInitConfig, path: str | Path | None = None,
             prior_sigmas: tuple[float, float, float] | None = None) -> InitialState:
    """Roll, pitch and gyro bias from the still period around t_ns; yaw, position, velocity 0.

    The accelerometer bias is left at 0: at rest it is indistinguishable from a tilt. prior_sigmas
    (tilt, yaw, position): the prior's pose covariance, roll and pitch as loose as that tilt (world
    axes; None: the prior's own sigmas).
    """
    period = still_period(imu, t_ns, cfg)
    if isinstance(period, NotStill):
        raise InputError(path, f"--init static: the IMU is not still at the first keyframe (t = {t_ns} ns): "
                               f"{period.reason}; a moving start needs --init visual-inertial "
                               f"(or --init groundtruth)")
    i0, i1 = period.i0, period.i1
    t = imu.t_ns
    acc_mean = imu.acc[i0:i1].mean(axis=0)
    R = gravity_aligned_rotation(acc_mean)
    pose_cov = None
    if prior_sigmas is not None:
        tilt, yaw, position = prior_sigmas
        pose_cov = np.zeros((6, 6))  # Pose3 tangent: rotation about the body axes (R^T cov_W R), position
        pose_cov[:3, :3] = R.T @ np.diag([tilt**2, tilt**2, yaw**2]) @ R
        pose_cov[3:, 3:] = position**2 * np.eye(3)
    return InitialState(int(t_ns), R, np.zeros(3), np.zeros(3), still_gyro_bias(imu, period), np.zeros(3), "static",
                        int(t[i0]), int(t[i1 - 1]), pose_covariance=pose_cov)
