"""The IMU noise model: continuous-time densities, from imu0/sensor.yaml or configs/imu.yaml.

Units are the datasheet's (and EuRoC's and GTSAM's): white-noise densities in
rad/(s sqrt(Hz)) and m/(s^2 sqrt(Hz)), random walks in rad/(s^2 sqrt(Hz)) and
m/(s^3 sqrt(Hz)). The discrete white-noise covariance of a sample of length dt is
density^2 / dt (paper Sec. V, after eq. 31); a bias random walk over dt_ij has
covariance dt_ij * walk^2 (eq. 47).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from vio_cli.io.euroc import ImuSensor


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


@dataclass(frozen=True)
class NoiseOverrides:
    """null keys keep the value of imu0/sensor.yaml."""

    gyro_noise_density: float | None = None
    acc_noise_density: float | None = None
    gyro_random_walk: float | None = None
    acc_random_walk: float | None = None

    def validate(self) -> None:
        for k, v in self.__dict__.items():
            if v is not None and not v > 0:
                raise ValueError(k, f"must be a positive number, got {v}")


@dataclass(frozen=True)
class ImuConfig:
    """configs/imu.yaml."""

    noise: NoiseOverrides = field(default_factory=NoiseOverrides)
    # magnitude of world gravity, pointing along -z of the world (EuRoC and GTSAM's MakeSharedU)
    gravity: float = 9.81

    def validate(self) -> None:
        if not self.gravity > 0:
            raise ValueError("gravity", f"must be positive, got {self.gravity}")

    def resolve(self, sensor: ImuSensor) -> ImuNoise:
        base = ImuNoise.from_sensor(sensor)
        given = {k: v for k, v in self.noise.__dict__.items() if v is not None}
        return replace(base, **given)
