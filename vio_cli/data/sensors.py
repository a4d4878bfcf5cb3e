"""Sensor data and calibration. Conventions (EuRoC's): integer nanosecond timestamps; the body frame
is the IMU frame; ``T_BS`` is a sensor's pose in the body frame (maps sensor to body coordinates)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np


@dataclass(frozen=True)
class ImuSamples:
    """Raw IMU samples: t_ns (N,) int64, gyro (N,3) rad/s, acc (N,3) m/s^2, body frame."""

    t_ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray

    def __len__(self) -> int:
        return len(self.t_ns)

    def slice_ns(self, t0_ns: int, t1_ns: int) -> "ImuSamples":
        k = (self.t_ns >= t0_ns) & (self.t_ns <= t1_ns)
        return ImuSamples(self.t_ns[k], self.gyro[k], self.acc[k])

    @property
    def rate_hz(self) -> float:
        """The mean sample rate over the recording (0 for fewer than two samples)."""
        if len(self) < 2:
            return 0.0
        return (len(self) - 1) / ((self.t_ns[-1] - self.t_ns[0]) * 1e-9)


@dataclass(frozen=True)
class ImuSensor:
    """IMU calibration: continuous-time noise densities and random walks."""

    rate_hz: float
    gyro_noise_density: float  # rad / s / sqrt(Hz)
    gyro_random_walk: float  # rad / s^2 / sqrt(Hz)
    acc_noise_density: float  # m / s^2 / sqrt(Hz)
    acc_random_walk: float  # m / s^3 / sqrt(Hz)
    T_BS: np.ndarray = field(default_factory=lambda: np.eye(4))


DISTORTION_MODELS = ("radial-tangential", "equidistant", "none")


@dataclass(frozen=True)
class CameraSensor:
    """Camera calibration: pinhole intrinsics, distortion, extrinsics T_BS, resolution."""

    resolution: tuple[int, int]  # width, height
    intrinsics: tuple[float, float, float, float]  # fu, fv, cu, cv
    distortion_model: str  # one of DISTORTION_MODELS
    distortion_coefficients: tuple[float, ...]
    T_BS: np.ndarray
    rate_hz: float
    camera_model: str = "pinhole"
    # the camera clock's offset from the IMU clock, t_imu = t_cam + time_offset_s (sensor.yaml key
    # time_offset_s, e.g. from `vio calibrate`); the dataset readers shift the frame times by it
    time_offset_s: float = 0.0

    @property
    def K(self) -> np.ndarray:
        fu, fv, cu, cv = self.intrinsics
        return np.array([[fu, 0.0, cu], [0.0, fv, cv], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraFrames:
    """A camera's image timestamps and file names (relative to `folder`), listed in `source`.

    A recording that holds its images in a stream (a ROS bag) gives `images` instead of files:
    images(t_ns) yields (t, grayscale uint8 image or None when undecodable, problem) for those frame
    times, in order, decoding each one only when it is asked for (nothing kept in memory)."""

    t_ns: np.ndarray
    filenames: tuple[str, ...]
    folder: Path
    source: Path | None = None
    images: Callable[[np.ndarray], Iterator[tuple[int, np.ndarray | None, str]]] | None = field(
        default=None, compare=False, repr=False)


@dataclass(frozen=True)
class Frame:
    """A decoded camera image: uint8 grayscale at full resolution, and the time decoding it took."""

    t_ns: int
    image: np.ndarray
    decode_ms: float = 0.0
