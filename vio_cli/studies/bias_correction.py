"""The paper's Fig. 11: the error of the first-order bias correction of the preintegrated
measurements (eq. 44) against integrating again with the new bias, as the bias perturbation grows.

As in the paper: 100 random IMU samples integrated with a bias estimate b_i, then a random perturbation
delta_b of each magnitude applied to both the gyroscope and the accelerometer bias; integrating again
at b_i + delta_b is the ground truth the first-order correction is compared with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.data import ImuSamples
from vio_cli.geometry import so3
from vio_cli.geometry.rigid import gravity_vector
from vio_cli.imu.factor_math import correct_for_bias
from vio_cli.imu.noise import ImuNoise
from vio_cli.imu.preintegration import preintegrate_intervals, preintegrate_sequences

# EuRoC's ADIS16448 (the noise only sets the covariances, which the correction does not use)
NOISE = ImuNoise(1.6968e-4, 2.0e-3, 1.9393e-5, 3.0e-3)


@dataclass(frozen=True)
class BiasCorrectionErrors:
    magnitudes: np.ndarray  # (M,) |delta_b| of both biases
    errors: np.ndarray  # (M, 3) median over trials of the correction's error: dR [rad], dv [m/s], dp [m]
    changes: np.ndarray  # (M, 3) median size of the change the correction accounts for


def bias_correction_errors(magnitudes, n_trials: int = 40, n_samples: int = 100, dt: float = 0.005,
                           seed: int = 9) -> BiasCorrectionErrors:
    rng = np.random.default_rng(seed)
    magnitudes = np.asarray(magnitudes, dtype=float)
    g = 9.81
    gyro = rng.normal(0, 0.5, (n_trials, n_samples, 3))
    acc = rng.normal(0, 2.0, (n_trials, n_samples, 3)) + [0, 0, g]
    bias_g = rng.normal(0, 0.01, (n_trials, 3))
    bias_a = rng.normal(0, 0.1, (n_trials, 3))
    unit = rng.normal(size=(n_trials, 2, 3))
    unit /= np.linalg.norm(unit, axis=2, keepdims=True)
    offsets = np.arange(n_trials + 1) * n_samples
    flat_g, flat_a, flat_dt = gyro.reshape(-1, 3), acc.reshape(-1, 3), np.full(n_trials * n_samples, dt)
    base = preintegrate_sequences(flat_g, flat_a, flat_dt, offsets, bias_g, bias_a, NOISE)
    # a Preintegrated (what correct_for_bias takes) holding the trials' integrations
    t = np.arange(n_samples + 1, dtype=np.int64) * int(round(dt * 1e9))
    pre = preintegrate_intervals(ImuSamples(t, gyro[0], acc[0]), [0] * n_trials, [t[-1]] * n_trials,
                                 bias_g, bias_a, NOISE, gravity_vector(g))
    pre = type(pre)(**{**pre.__dict__, **base})
    errors = np.zeros((len(magnitudes), 3))
    changes = np.zeros((len(magnitudes), 3))
    for i, mag in enumerate(magnitudes):
        dbg, dba = mag * unit[:, 0], mag * unit[:, 1]
        again = preintegrate_sequences(flat_g, flat_a, flat_dt, offsets, bias_g + dbg, bias_a + dba, NOISE)
        e, c = np.zeros((n_trials, 3)), np.zeros((n_trials, 3))
        for k in range(n_trials):
            dR, dv, dp = correct_for_bias(pre, k, bias_g[k] + dbg[k], bias_a[k] + dba[k])
            e[k] = [np.linalg.norm(so3.log(dR.T @ again["dR"][k])), np.linalg.norm(dv - again["dv"][k]),
                    np.linalg.norm(dp - again["dp"][k])]
            c[k] = [np.linalg.norm(so3.log(pre.dR[k].T @ again["dR"][k])), np.linalg.norm(pre.dv[k] - again["dv"][k]),
                    np.linalg.norm(pre.dp[k] - again["dp"][k])]
        errors[i], changes[i] = np.median(e, axis=0), np.median(c, axis=0)
    return BiasCorrectionErrors(magnitudes, errors, changes)
