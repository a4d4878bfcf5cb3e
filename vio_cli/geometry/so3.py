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


# Log reads the axis from the symmetric part of R above pi - _NEAR_PI (see `log`).
_NEAR_PI = 0.1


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
    k = _kernels()
    # the compiled loops evaluate both branches of the series switch-over (vectorised, then
    # selected), so 0/0 in the discarded one raises numpy's floating-point flags: not an error
    with np.errstate(invalid="ignore", divide="ignore"):
        return t2, k.exp_coefficient_a(t2), k.exp_coefficient_b(t2), k.exp_coefficient_c(t2)


def exp(phi: np.ndarray) -> np.ndarray:
    """Exp: R^3 -> SO(3), Rodrigues' formula (eq. 3, 6)."""
    phi = np.asarray(phi, dtype=float)
    _, a, b, _ = _angle_coefficients(phi)
    W = hat(phi)
    W2 = W @ W
    return np.eye(3) + a[..., None, None] * W + b[..., None, None] * W2


def log(R: np.ndarray) -> np.ndarray:
    """Log: SO(3) -> R^3 (eq. 5, 6), the rotation vector with norm in [0, pi].

    Three regimes: the series near identity, eq. 5 in the bulk, and near pi the axis
    from R + R^T = 2 a a^T sin^2... (the symmetric part), with its sign taken from the
    skew part so that the result is continuous.
    """
    R = np.asarray(R, dtype=float)
    tr = np.trace(R, axis1=-2, axis2=-1)
    cos_t = np.clip((tr - 1.0) * 0.5, -1.0, 1.0)
    skew = vee(R - np.swapaxes(R, -1, -2)) * 0.5  # = sin(t) * axis
    sin_t = np.linalg.norm(skew, axis=-1)
    t = np.arctan2(sin_t, cos_t)  # better conditioned than arccos near 0 and pi

    small = t < _kernels().SMALL_ANGLE
    # t / sin(t) amplifies rounding in R by 1/sin(t) (5e-13 at pi - 1e-3); the symmetric-part
    # branch below is accurate to ~eps for any t > pi/2, so use it well before pi.
    near_pi = t > np.pi - _NEAR_PI
    # bulk and small angle: phi = t / sin(t) * skew
    ts = np.where(small | near_pi, 1.0, t)
    factor = np.where(small, 1.0 + t * t / 6.0 + 7.0 * t ** 4 / 360.0, ts / np.where(small | near_pi, 1.0, np.sin(ts)))
    out = factor[..., None] * skew

    if np.any(near_pi):
        # R = I + sin t W + (1 - cos t) W^2 with W = hat(axis); W^2 = a a^T - I, so
        # (R + R^T)/2 - cos t I = (1 - cos t) a a^T. Take the column of largest norm.
        Rp = R[near_pi]
        Ct = cos_t[near_pi]
        M = 0.5 * (Rp + np.swapaxes(Rp, -1, -2)) - Ct[:, None, None] * np.eye(3)
        M = M / (1.0 - Ct)[:, None, None]  # = a a^T
        col = np.argmax(np.einsum("nii->ni", M), axis=-1)
        axis = M[np.arange(len(col)), :, col]
        axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
        # sign: skew part is sin(t) * axis, sin(t) > 0 when t < pi
        sign = np.sign(np.einsum("ni,ni->n", axis, skew[near_pi]))
        sign = np.where(sign == 0, 1.0, sign)
        out[near_pi] = (sign * t[near_pi])[:, None] * axis
    return out


def right_jacobian(phi: np.ndarray) -> np.ndarray:
    """Right Jacobian Jr of SO(3) (eq. 8): Exp(phi + d) ~ Exp(phi) Exp(Jr(phi) d), eq. 7."""
    phi = np.asarray(phi, dtype=float)
    _, _, b, c = _angle_coefficients(phi)
    W = hat(phi)
    return np.eye(3) - b[..., None, None] * W + c[..., None, None] * (W @ W)


def right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """Inverse right Jacobian (eq. 9-10): Log(Exp(phi) Exp(d)) ~ phi + Jr^-1(phi) d.

    The coefficient of W^2 is 1/t^2 - (1 + cos t) / (2 t sin t); it is singular at
    t = 2 pi but finite at pi (1/pi^2), so only the small-angle series is needed.
    It is evaluated as 1/t^2 - 1 / (2 t tan(t/2)) (since (1 + cos t)/sin t = cot(t/2)),
    which avoids the 0/0 of (1 + cos t)/sin t near pi (that form lost ~1e-9 at pi - 1e-9).
    """
    phi = np.asarray(phi, dtype=float)
    t2 = np.einsum("...i,...i->...", phi, phi)
    t = np.sqrt(t2)
    small = t < _kernels().SMALL_ANGLE
    ts = np.where(small, 1.0, t)
    d = np.where(
        small,
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
        1.0 / (ts * ts) - 1.0 / (2.0 * ts * np.tan(0.5 * ts)),
    )
    W = hat(phi)
    return np.eye(3) + 0.5 * W + d[..., None, None] * (W @ W)


def normalize_rotation(R: np.ndarray) -> np.ndarray:
    """Nearest rotation matrix (SVD projection), for matrices read from files."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=float))
    D = np.ones(U.shape[:-1])
    D[..., -1] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[..., None, :]) @ Vt


def yaw_pitch_roll(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z-Y-X Euler angles (rad) of R = Rz(yaw) Ry(pitch) Rx(roll), stacked over leading axes."""
    R = np.asarray(R, dtype=float)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return yaw, pitch, roll
