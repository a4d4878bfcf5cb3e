"""Configuration of the IMU stage (configs/imu.yaml) and of the still-period detection."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from vio_cli.data import ImuSensor
from vio_cli.imu.noise import ImuNoise


@dataclass(frozen=True)
class NoiseOverrides:
    """null keys keep the value of the IMU's calibration (imu0/sensor.yaml)."""

    gyro_noise_density: float | None = None
    acc_noise_density: float | None = None
    gyro_random_walk: float | None = None
    acc_random_walk: float | None = None

    def validate(self) -> None:
        for k, v in self.__dict__.items():
            if v is not None and not 0 < v <= MAX_NOISE:
                raise ValueError(k, f"must be in (0, {MAX_NOISE:g}] (continuous-time density, SI units), got {v}")


# the noise densities of real IMUs are 1e-5 .. 1e-1 (rad/s or m/s^2 per sqrt(Hz)); far above, the noise
# swamps every signal and the covariance propagation overflows
MAX_NOISE = 100.0


@dataclass(frozen=True)
class ImuConfig:
    """configs/imu.yaml."""

    noise: NoiseOverrides = field(default_factory=NoiseOverrides)
    # magnitude of world gravity, pointing along -z of the world (EuRoC and GTSAM's MakeSharedU)
    gravity: float = 9.81

    def validate(self) -> None:
        if not 0 < self.gravity <= 100:
            raise ValueError("gravity", f"must be in (0, 100] m/s^2, got {self.gravity}")

    def resolve(self, sensor: ImuSensor) -> ImuNoise:
        base = ImuNoise.from_sensor(sensor)
        given = {k: v for k, v in self.noise.__dict__.items() if v is not None}
        return replace(base, **given)


@dataclass(frozen=True)
class StaticInitConfig:
    """The still period around a time, detected from the IMU (vio_cli.imu.still).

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
