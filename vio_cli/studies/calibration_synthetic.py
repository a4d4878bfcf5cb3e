"""Synthetic camera-IMU calibration data with exact answers (shared by the calibration tests and
benchmarks): a sinusoidal body rate about all axes, its gyro, and the camera rotations between frames
that a known R_BC and time offset make of it."""

from __future__ import annotations

import numpy as np

from vio_cli.calibration.visual import VisualRotations
from vio_cli.data import ImuSamples
from vio_cli.frontend.gyro import body_orientations
from vio_cli.geometry import so3

T0_NS = 1_600_000_000_000_000_000


def body_rate(t_s: np.ndarray, axes: str = "xyz") -> np.ndarray:
    """rad/s: sums of sines on each axis in `axes` (different frequencies: all axes excited)."""
    w = np.zeros((len(t_s), 3))
    spec = {"x": (0, 1.1, 0.7, 0.3, 2.3), "y": (1, 0.9, 0.9, 0.5, 1.7), "z": (2, 1.4, 0.5, 0.4, 2.9)}
    for name in axes:
        i, a1, f1, a2, f2 = spec[name]
        w[:, i] = a1 * np.sin(2 * np.pi * f1 * t_s + i) + a2 * np.sin(2 * np.pi * f2 * t_s + 2 * i)
    return w


def synthetic_calibration_data(R_BC: np.ndarray, offset_s: float, *, duration_s: float = 12.0,
                               imu_rate_hz: float = 200.0, camera_rate_hz: float = 20.0,
                               bias=(0.004, -0.006, 0.003), gyro_noise_density: float = 0.0,
                               visual_noise_rad: float = 0.0, axes: str = "xyz", seed: int = 0
                               ) -> tuple[VisualRotations, ImuSamples]:
    """Consecutive-frame camera rotations R_C1C2 = R_BC^T R_B(t0 + d)^T R_B(t1 + d) R_BC (the true gyro
    integrated, t_imu = t_cam + d) and the measured gyro (bias + white noise of the given density)."""
    rng = np.random.default_rng(seed)
    t_imu = T0_NS + np.round(np.arange(0.0, duration_s, 1.0 / imu_rate_hz) * 1e9).astype(np.int64)
    true = ImuSamples(t_imu, body_rate((t_imu - T0_NS) * 1e-9, axes), np.zeros((len(t_imu), 3)))
    # camera frames well inside the IMU span, at a phase between IMU samples
    t_cam = T0_NS + np.round((0.5 + 0.0123 + np.arange(0.0, duration_s - 1.0, 1.0 / camera_rate_hz)) * 1e9
                             ).astype(np.int64)
    R_WB = body_orientations(true, t_cam + int(round(offset_s * 1e9)))
    R_B1B2 = np.swapaxes(R_WB[:-1], -1, -2) @ R_WB[1:]
    R_C1C2 = R_BC.T @ R_B1B2 @ R_BC
    if visual_noise_rad > 0:
        R_C1C2 = R_C1C2 @ so3.exp(rng.normal(0.0, visual_noise_rad, (len(R_C1C2), 3)))
    sigma = gyro_noise_density * np.sqrt(imu_rate_hz)
    gyro = true.gyro + np.asarray(bias, dtype=float) + rng.normal(0.0, 1.0, true.gyro.shape) * sigma
    visual = VisualRotations(t0_ns=t_cam[:-1], t1_ns=t_cam[1:], R_C1C2=R_C1C2,
                             n_inliers=np.full(len(R_C1C2), 100), used_essential=np.zeros(len(R_C1C2), bool))
    return visual, ImuSamples(t_imu, gyro, true.acc)
