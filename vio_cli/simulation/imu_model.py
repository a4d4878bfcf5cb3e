"""IMU measurements from the true kinematics: the sensor model of eq. 27-28 with random-walk biases.

    gyro_k = B_omega_WB(t_k) + bg_k + eta_g,k                         (eq. 27)
    acc_k  = R_WB(t_k)^T (W_a(t_k) - W_g) + ba_k + eta_a,k           (eq. 28), W_g = (0, 0, -g)
    eta ~ N(0, density^2 / dt)             (discrete white noise, Sec. V after eq. 31)
    b_{k+1} = b_k + N(0, walk^2 dt)        (the Brownian bias of eq. 46-47)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.geometry.rigid import gravity_vector
from vio_cli.simulation.config import ImuSimConfig
from vio_cli.simulation.trajectory import Kinematics


@dataclass(frozen=True)
class ImuStreams:
    """Independent random streams, so that switching one noise source off leaves the others unchanged."""

    gyro_white: np.random.Generator
    acc_white: np.random.Generator
    gyro_walk: np.random.Generator
    acc_walk: np.random.Generator


def true_imu(kin: Kinematics, gravity: float) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free, bias-free (angular rate, specific force) in the body frame (eq. 27-28)."""
    specific_force = np.einsum("nji,nj->ni", kin.R, kin.a - gravity_vector(gravity))
    return kin.omega.copy(), specific_force


def bias_random_walk(initial: np.ndarray, walk_density: float, dt: float, n: int, enabled: bool,
                     rng: np.random.Generator) -> np.ndarray:
    """(n,3) bias at each sample: b_0 = initial, increments N(0, walk^2 dt) (eq. 47)."""
    b = np.broadcast_to(np.asarray(initial, dtype=float), (n, 3)).copy()
    if enabled and n > 1:
        steps = rng.standard_normal((n - 1, 3)) * (walk_density * np.sqrt(dt))
        b[1:] += np.cumsum(steps, axis=0)
    return b


def white_noise(density: float, dt: float, n: int, enabled: bool, rng: np.random.Generator) -> np.ndarray:
    """(n,3) discrete white noise with sigma = density / sqrt(dt)."""
    if not enabled:
        return np.zeros((n, 3))
    return rng.standard_normal((n, 3)) * (density / np.sqrt(dt))


def simulate_imu(kin: Kinematics, cfg: ImuSimConfig, dt: float, streams: ImuStreams):
    """(gyro, acc, bias_gyro, bias_acc), each (N,3), at the times of `kin`."""
    n = len(kin.t)
    omega, force = true_imu(kin, cfg.gravity)
    bg = bias_random_walk(cfg.initial_gyro_bias, cfg.gyro_random_walk, dt, n, cfg.bias_random_walk, streams.gyro_walk)
    ba = bias_random_walk(cfg.initial_acc_bias, cfg.acc_random_walk, dt, n, cfg.bias_random_walk, streams.acc_walk)
    gyro = omega + bg + white_noise(cfg.gyro_noise_density, dt, n, cfg.white_noise, streams.gyro_white)
    acc = force + ba + white_noise(cfg.acc_noise_density, dt, n, cfg.white_noise, streams.acc_white)
    return gyro, acc, bg, ba
