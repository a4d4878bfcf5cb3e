"""SO(3) toolkit of the paper's Sec. III-A (eq. 1-11), vectorised over leading axes.

Every function accepts a single vector/matrix or a stack of them (shape (..., 3) or
(..., 3, 3)) and returns the same leading shape. Near angle 0 the closed forms are
replaced by their Taylor series, so results stay accurate to machine precision;
`log` is accurate near pi as well (there the axis is read from the symmetric part
of R instead of its skew part, which vanishes).
"""

from __future__ import annotations

import functools

import numpy as np


@functools.cache
def _kernels():
    """The compiled kernels (vio_cli.geometry.kernels), imported when first needed: numba is heavy."""
    from vio_cli.geometry import kernels

    return kernels


def hat(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of w (eq. 1): hat(a) @ b == cross(a, b)."""
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def vee(S: np.ndarray) -> np.ndarray:
    """Inverse of `hat`: the vector of a skew-symmetric matrix."""
    S = np.asarray(S, dtype=float)
    return np.stack([S[..., 2, 1], S[..., 0, 2], S[..., 1, 0]], axis=-1)


def _angle_coefficients(phi: np.ndarray):
    """theta^2 and the coefficients a, b, c shared by Exp and Jr (vio_cli.geometry.kernels)."""
    t2 = np.einsum("...i,...i->...", phi, phi)
    return (t2, *_kernels().exp_coefficient_arrays(t2))


def exp(phi: np.ndarray) -> np.ndarray:
    """Exp: R^3 -> SO(3), Rodrigues' formula (eq. 3, 6)."""
    phi = np.asarray(phi, dtype=float)
    _, a, b, _ = _angle_coefficients(phi)
    W = hat(phi)
    W2 = W @ W
    return np.eye(3) + a[..., None, None] * W + b[..., None, None] * W2


def log(R: np.ndarray) -> np.ndarray:
    """Log: SO(3) -> R^3 (eq. 5, 6), the rotation vector with norm in [0, pi], accurate near the
    identity and near pi (vio_cli.geometry.kernels.log_rotation: the one implementation)."""
    R = np.asarray(R, dtype=float)
    return _kernels().log_rotations(R)


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian Jr of SO(3) (eq. 8): Exp(phi + d) ~ Exp(phi) Exp(Jr(phi) d), eq. 7."""
    phi = np.asarray(phi, dtype=float)
    _, _, b, c = _angle_coefficients(phi)
    W = hat(phi)
    return np.eye(3) - b[..., None, None] * W + c[..., None, None] * (W @ W)


def right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian (eq. 9-10): Log(Exp(phi) Exp(d)) ~ phi + Jr^-1(phi) d, as
    I + W/2 + d W^2 (the coefficient d from vio_cli.geometry.kernels.jr_inverse_coefficient)."""
    phi = np.asarray(phi, dtype=float)
    t2 = np.einsum("...i,...i->...", phi, phi)
    d = _kernels().jr_inverse_coefficient_array(t2)
    W = hat(phi)
    return np.eye(3) + 0.5 * W + np.asarray(d)[..., None, None] * (W @ W)


def normalize_rotation(R: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (SVD projection), for matrices read from files."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    D = np.ones(U.shape[:-1])
    D[..., -1] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[..., None, :]) @ Vt


def rotation_angle_deg(R: np.ndarray) -> float:
    """The angle of one rotation R (3,3), degrees, from its trace (arccos: good to about 1e-6 deg near 0
    and 180 deg, ample for thresholds; `log` is the accurate one)."""
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def yaw_pitch_roll(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z-Y-X Euler angles (rad) of R = Rz(yaw) Ry(pitch) Rx(roll), stacked over leading axes."""
    R = np.asarray(R, dtype=float)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return yaw, pitch, roll
