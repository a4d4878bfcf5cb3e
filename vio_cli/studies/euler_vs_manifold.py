"""The paper's Sec. VIII-A5 (Fig. 12, 13): the Euler-angle formulation of the original preintegration
(App. E, vio_cli.imu.euler) against the on-manifold one (eq. 30, 63; vio_cli.imu.preintegration).

- integration_errors (Fig. 12a): a body rate of magnitude |omega| about a random axis, held for
  `duration_s`, integrated in steps of dt: the Euler angles (eq. 84) against the exact rotation
  R0 Exp(omega T); the on-manifold product of Exp(omega dt) steps, for comparison, is exact.
- log_likelihood_under_transformations (Fig. 12b): the negative log-likelihood of a rotation estimate
  given a measurement, 1/2 |theta_meas - theta|^2_Sigma in Euler angles or 1/2 |Log(R_meas^T R)|^2_Sigma
  on SO(3) (eq. 16), when the world frame is rotated by growing angles about random axes: the
  manifold's is invariant (it is "fair"), the Euler angles' is not.
- covariance_kl_vs_pitch (Fig. 13): trajectories whose pitch reaches theta_max; the rotation
  covariance propagated in Euler angles (eq. 85) and on the manifold (eq. 63), each against the sample
  covariance of Monte Carlo draws of the noisy gyro expressed in the same chart, as KL divergences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.evaluation.statistics import gaussian_kl
from vio_cli.geometry import so3
from vio_cli.imu.euler import euler_from_rotation, integrate_euler, propagate_euler_covariance, rotation_from_euler
from vio_cli.imu.noise import ImuNoise
from vio_cli.imu.preintegration import preintegrate_sequences


def _random_axes(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.standard_normal((n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _random_attitudes(rng: np.random.Generator, n: int, max_pitch_deg: float = 30.0) -> np.ndarray:
    """(roll, pitch, yaw) of n random attitudes away from gimbal lock."""
    lim = np.radians(max_pitch_deg)
    return np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-lim, lim, n), rng.uniform(-np.pi, np.pi, n)])


@dataclass(frozen=True)
class IntegrationErrors:
    rates: np.ndarray  # (R,) |omega| rad/s
    dts: np.ndarray  # (D,) step s
    euler_deg: np.ndarray  # (D, R) median over axes of the Euler integration's rotation error
    manifold_deg: np.ndarray  # (D, R) the same for the on-manifold integration (eq. 30)


def integration_errors(rates, dts, duration_s: float = 1.0, n_axes: int = 20, seed: int = 0) -> IntegrationErrors:
    """Fig. 12a: rotation error (deg) after duration_s of a constant body rate, per step and rate."""
    rng = np.random.default_rng(seed)
    rates, dts = np.asarray(rates, float), np.asarray(dts, float)
    axes = _random_axes(rng, n_axes)
    starts = _random_attitudes(rng, n_axes)
    euler = np.empty((len(dts), len(rates)))
    manifold = np.empty_like(euler)
    for i, dt in enumerate(dts):
        n = int(round(duration_s / dt))
        for j, rate in enumerate(rates):
            e, m = [], []
            for axis, start in zip(axes, starts):
                omega = rate * axis
                R0 = rotation_from_euler(start)
                exact = R0 @ so3.exp(omega * dt * n)
                angles = integrate_euler(start, np.tile(omega, (n, 1)), dt)[-1]
                e.append(np.linalg.norm(so3.log(exact.T @ rotation_from_euler(angles))))
                R = R0.copy()
                step = so3.exp(omega * dt)
                for _ in range(n):
                    R = R @ step
                m.append(np.linalg.norm(so3.log(exact.T @ R)))
            euler[i, j], manifold[i, j] = np.degrees(np.median(e)), np.degrees(np.median(m))
    return IntegrationErrors(rates, dts, euler, manifold)


@dataclass(frozen=True)
class LikelihoodUnderTransformations:
    angles_deg: np.ndarray  # (A,) rotation angle of the world-frame change
    euler: np.ndarray  # (A, T) negative log-likelihood, Euler angles, per trial
    manifold: np.ndarray  # (A, T) on SO(3)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def log_likelihood_under_transformations(angles_deg, n_trials: int = 10, sigma_rad: float = 0.05,
                                         seed: int = 0) -> LikelihoodUnderTransformations:
    """Fig. 12b: L of the same estimate and measurement seen from world frames rotated by each angle
    about a random axis (one axis, measurement and estimate per trial). Sigma = sigma^2 I in both charts."""
    rng = np.random.default_rng(seed)
    angles = np.radians(np.asarray(angles_deg, float))
    euler = np.empty((len(angles), n_trials))
    manifold = np.empty_like(euler)
    for t in range(n_trials):
        R_meas = rotation_from_euler(_random_attitudes(rng, 1)[0])
        R_est = R_meas @ so3.exp(rng.normal(0, sigma_rad, 3))
        axis = _random_axes(rng, 1)[0]
        for a, angle in enumerate(angles):
            R_W = so3.exp(angle * axis)
            d_euler = _wrap(euler_from_rotation(R_W @ R_meas) - euler_from_rotation(R_W @ R_est))
            d_manifold = so3.log((R_W @ R_meas).T @ (R_W @ R_est))
            euler[a, t] = 0.5 * float(d_euler @ d_euler) / sigma_rad**2
            manifold[a, t] = 0.5 * float(d_manifold @ d_manifold) / sigma_rad**2
    return LikelihoodUnderTransformations(np.degrees(angles), euler, manifold)


@dataclass(frozen=True)
class CovarianceKl:
    max_pitch_deg: np.ndarray  # (P,)
    euler: np.ndarray  # (P,) KL(sampled || propagated), Euler angles (eq. 85)
    manifold: np.ndarray  # (P,) the same on the manifold (eq. 63)
    sampling: np.ndarray  # (P,) the KL a sample of that size has from its own model (the floor)


def pitch_trajectory(max_pitch_rad: float, duration_s: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Attitudes (roll, pitch, yaw) at the steps and the body rates held over them: pitch rising to
    max_pitch at mid-interval and back, with some roll and yaw, the rates from the Euler rates
    (omega = E'(theta) theta_dot, geometry.rigid.euler_zyx_rates_to_body_rate)."""
    from vio_cli.geometry.rigid import euler_zyx_rates_to_body_rate

    t = (np.arange(int(round(duration_s / dt))) + 0.5) * dt  # mid-step: the rate held over each step
    w = np.pi / duration_s
    roll, droll = 0.3 * np.sin(2 * w * t), 0.6 * w * np.cos(2 * w * t)
    pitch, dpitch = max_pitch_rad * np.sin(w * t), max_pitch_rad * w * np.cos(w * t)
    yaw, dyaw = 0.5 * t, np.full_like(t, 0.5)
    omega = euler_zyx_rates_to_body_rate(pitch, roll, dyaw, dpitch, droll)
    return np.column_stack([roll, pitch, yaw]), omega


def covariance_kl_vs_pitch(max_pitch_deg, duration_s: float = 1.0, dt: float = 0.005, n_samples: int = 2000,
                           gyro_noise_density: float = 1e-2, seed: int = 0) -> CovarianceKl:
    """Fig. 13. The ground truth of each chart's covariance: n_samples noisy gyro sequences integrated
    exactly on the manifold, their final rotation expressed in that chart (Log(R_true^T R) for the
    manifold, Euler angles minus the true ones for Euler)."""
    rng = np.random.default_rng(seed)
    noise = ImuNoise(gyro_noise_density, 0.0, 0.0, 0.0)
    euler_kl, manifold_kl, floor = [], [], []
    for pitch_max in np.radians(np.asarray(max_pitch_deg, float)):
        angles, omega = pitch_trajectory(pitch_max, duration_s, dt)
        n = len(omega)
        start = np.array([0.0, 0.0, 0.0])
        sd = gyro_noise_density / np.sqrt(dt)
        noisy = omega + sd * rng.standard_normal((n_samples, n, 3))
        gyro = np.vstack([omega, noisy.reshape(-1, 3)])
        out = preintegrate_sequences(gyro, np.zeros_like(gyro), np.full(len(gyro), dt),
                                     np.arange(n_samples + 2) * n, 0.0, 0.0, noise)
        dR0, dR = out["dR"][0], out["dR"][1:]
        model_manifold = out["cov"][0][:3, :3]
        sampled_manifold = np.cov(so3.log(dR0.T @ dR), rowvar=False)
        R0 = rotation_from_euler(start)
        theta_true = euler_from_rotation(R0 @ dR0)
        theta_samples = euler_from_rotation(R0 @ dR)
        sampled_euler = np.cov(_wrap(theta_samples - theta_true), rowvar=False)
        _, model_euler = propagate_euler_covariance(start, omega, dt, gyro_noise_density)
        euler_kl.append(gaussian_kl(sampled_euler, model_euler))
        manifold_kl.append(gaussian_kl(sampled_manifold, model_manifold))
        floor.append(3 * 4 / (4 * n_samples))
    return CovarianceKl(np.asarray(max_pitch_deg, float), np.array(euler_kl), np.array(manifold_kl), np.array(floor))
