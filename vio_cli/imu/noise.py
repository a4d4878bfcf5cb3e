"""The IMU noise model: continuous-time densities, from the IMU's calibration (imu0/sensor.yaml) or
configs/imu.yaml.

Units are the datasheet's (and EuRoC's and GTSAM's): white-noise densities in
rad/(s sqrt(Hz)) and m/(s^2 sqrt(Hz)), random walks in rad/(s^2 sqrt(Hz)) and
m/(s^3 sqrt(Hz)). The discrete white-noise covariance of a sample of length dt is
density^2 / dt (paper Sec. V, after eq. 31); a bias random walk over dt_ij has
covariance dt_ij * walk^2 (eq. 47).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.data import ImuSensor


@dataclass(frozen=True)
class ImuNoise:
    gyro_noise_density: float
    acc_noise_density: float
    gyro_random_walk: float
    acc_random_walk: float

    @classmethod
    def from_sensor(cls, sensor: ImuSensor) -> "ImuNoise":
        return cls(sensor.gyro_noise_density, sensor.acc_noise_density, sensor.gyro_random_walk,
                   sensor.acc_random_walk)

    def as_array(self) -> np.ndarray:
        """[gyro density, acc density, gyro walk, acc walk]: the `noise` array of Preintegrated."""
        return np.array([self.gyro_noise_density, self.acc_noise_density, self.gyro_random_walk,
                         self.acc_random_walk], dtype=np.float64)

    @classmethod
    def from_array(cls, noise: np.ndarray) -> "ImuNoise":
        n = [float(x) for x in noise]
        return cls(gyro_noise_density=n[0], acc_noise_density=n[1], gyro_random_walk=n[2], acc_random_walk=n[3])
