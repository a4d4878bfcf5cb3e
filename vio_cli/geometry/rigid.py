"""Rigid transforms (4x4, row-major as calibration files write them), rotations about the vertical,
and the z-up world's gravity (EuRoC's world and GTSAM's PreintegrationParams.MakeSharedU)."""

from __future__ import annotations

import numpy as np

from vio_cli.geometry import so3

# calibration files print a dozen digits or fewer: a rotation block off orthonormal by more than this
# is a wrong matrix (transposed, mistyped), not round-off
RIGID_TOLERANCE = 1e-4


def rigid_transform_problem(T) -> str | None:
    """None if T is a 4x4 rigid transform (rotation orthonormal within RIGID_TOLERANCE, det +1,
    bottom row [0 0 0 1]), else what is wrong with it."""
    try:
        M = np.asarray(T, dtype=float).reshape(4, 4)
    except (TypeError, ValueError):
        return "must be a 4x4 matrix (16 numbers, row-major)"
    if not np.all(np.isfinite(M)):
        return "has non-finite entries"
    R = M[:3, :3]
    if (np.abs(R @ R.T - np.eye(3)).max() > RIGID_TOLERANCE or np.linalg.det(R) < 0
            or np.abs(M[3] - [0, 0, 0, 1]).max() > 1e-9):
        return "is not a rigid transform"
    return None


def rotation_z(theta) -> np.ndarray:
    """Rz(theta), stacked over the shape of theta: (..., 3, 3)."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    Rz = np.zeros(theta.shape + (3, 3))
    Rz[..., 0, 0], Rz[..., 0, 1], Rz[..., 1, 0], Rz[..., 1, 1], Rz[..., 2, 2] = c, -s, s, c, 1.0
    return Rz


def gravity_vector(magnitude: float) -> np.ndarray:
    """World gravity of a z-up world: (0, 0, -g)."""
    return np.array([0.0, 0.0, -magnitude])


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


def euler_zyx_to_rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll), stacked (N,3,3)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    R = np.empty(np.shape(yaw) + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def euler_zyx_rates_to_body_rate(pitch, roll, dyaw, dpitch, droll) -> np.ndarray:
    """B_omega_WB = vee(R^T dR/dt) for R = Rz Ry Rx (the kinematics of eq. 29)."""
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    return np.stack([droll - dyaw * sp,
                     dpitch * cr + dyaw * sr * cp,
                     -dpitch * sr + dyaw * cr * cp], axis=-1)
