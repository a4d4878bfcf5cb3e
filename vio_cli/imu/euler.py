"""The Euler-angle baseline of the paper's App. E: rotation-rate integration in Euler angles (eq. 84)
and its first-order noise propagation (eq. 85), the formulation of the original preintegration
(Lupton and Sukkarieh, the paper's [2]) that Sec. VIII-A5 compares against (Fig. 12, 13).

Angles are Z-Y-X (yaw-pitch-roll) Euler angles theta = (roll phi, pitch theta, yaw psi) with
R = Rz(psi) Ry(theta) Rx(phi), as in geometry.so3.yaw_pitch_roll; omega is the body rate. The body
rate and the Euler-angle rates are related by omega = E'(theta) theta_dot, E' being the conjugate
Euler angle rate matrix (Diebel 2006, the paper's [72]); its inverse W(theta) = [E'(theta)]^-1 is

    [1, sin(phi) tan(theta), cos(phi) tan(theta)]
    [0, cos(phi),            -sin(phi)          ]
    [0, sin(phi) / cos(theta), cos(phi) / cos(theta)]

which is singular at pitch = +-90 deg (gimbal lock); its inverse E' is
geometry.rigid.euler_zyx_rates_to_body_rate. The integration is exact only to first order
in the step (the on-manifold integration, eq. 30, is exact for a rate held over the step).
"""

from __future__ import annotations

import numpy as np

from vio_cli.geometry import so3
from vio_cli.geometry.rigid import euler_zyx_to_rotation


def rotation_from_euler(angles: np.ndarray) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) of angles (..., 3) = (roll, pitch, yaw) -> (..., 3, 3)."""
    a = np.asarray(angles, dtype=float)
    return euler_zyx_to_rotation(a[..., 2], a[..., 1], a[..., 0])


def euler_from_rotation(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) (..., 3) of rotations (..., 3, 3), pitch in [-pi/2, pi/2] (the inverse of
    rotation_from_euler away from gimbal lock; so3.yaw_pitch_roll in this module's order)."""
    yaw, pitch, roll = so3.yaw_pitch_roll(R)
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_rate_matrix(angles: np.ndarray) -> np.ndarray:
    """W(theta) = [E'(theta)]^-1 (..., 3, 3): Euler-angle rates = W omega (the module docstring)."""
    a = np.asarray(angles, dtype=float)
    sr, cr = np.sin(a[..., 0]), np.cos(a[..., 0])
    tp, cp = np.tan(a[..., 1]), np.cos(a[..., 1])
    W = np.zeros(a.shape[:-1] + (3, 3))
    W[..., 0, 0] = 1.0
    W[..., 0, 1] = sr * tp
    W[..., 0, 2] = cr * tp
    W[..., 1, 1] = cr
    W[..., 1, 2] = -sr
    W[..., 2, 1] = sr / cp
    W[..., 2, 2] = cr / cp
    return W


def euler_rate_jacobian(angles: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """d (W(theta) omega) / d theta (3, 3), for the A_k of eq. 85."""
    r, p, _ = np.asarray(angles, dtype=float)
    w1, w2, w3 = np.asarray(omega, dtype=float)
    sr, cr, sp, cp = np.sin(r), np.cos(r), np.sin(p), np.cos(p)
    across = cr * w2 - sr * w3  # d/droll of (sin(roll) w2 + cos(roll) w3)
    along = sr * w2 + cr * w3
    J = np.zeros((3, 3))
    J[0, 0] = sp / cp * across
    J[0, 1] = along / cp**2
    J[1, 0] = -sr * w2 - cr * w3
    J[2, 0] = across / cp
    J[2, 1] = along * sp / cp**2
    return J


def integrate_euler(angles0: np.ndarray, omega: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Euler angles after integrating body rates omega (N,3) held over steps dt (N,) from angles0,
    theta_{k+1} = theta_k + W(theta_k) omega_k dt_k (eq. 84, noise-free). Returns (N+1, 3)."""
    omega = np.asarray(omega, dtype=float)
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (len(omega),))
    out = np.empty((len(omega) + 1, 3))
    out[0] = angles0
    for k in range(len(omega)):
        out[k + 1] = out[k] + euler_rate_matrix(out[k]) @ omega[k] * dt[k]
    return out


def propagate_euler_covariance(angles0: np.ndarray, omega: np.ndarray, dt: np.ndarray,
                               gyro_noise_density: float) -> tuple[np.ndarray, np.ndarray]:
    """The Euler angles and their covariance after integrating omega (N,3) over steps dt (N,), from
    angles0 with zero covariance: Sigma_{k+1} = A_k Sigma_k A_k^T + B_k Sigma_eta B_k^T (eq. 85), with
    A_k = I + d(W omega)/d theta dt, B_k = -W(theta_k) dt, and the discrete gyro noise
    Sigma_eta = density^2 / dt I (the noise model of vio_cli.imu.noise). Returns (angles, Sigma)."""
    omega = np.asarray(omega, dtype=float)
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (len(omega),))
    theta = np.array(angles0, dtype=float)
    S = np.zeros((3, 3))
    for k in range(len(omega)):
        W = euler_rate_matrix(theta)
        A = np.eye(3) + euler_rate_jacobian(theta, omega[k]) * dt[k]
        B = -W * dt[k]
        S = A @ S @ A.T + (gyro_noise_density**2 / dt[k]) * (B @ B.T)
        theta = theta + W @ omega[k] * dt[k]
    return theta, S
