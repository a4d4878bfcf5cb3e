"""Compiled (numba) scalar kernels of the SO(3) toolkit: the one implementation of the Exp and Jr
coefficients (eq. 3, 8), used by the vectorised `so3` functions and inlined into compiled loops
such as the preintegration kernel, plus the 3x3 products those loops need.

Exp(theta) = I + a W + b W^2 and Jr(theta) = I - b W + c W^2 with W = hat(theta), t = |theta| and
a = sin(t)/t, b = (1 - cos t)/t^2, c = (t - sin t)/t^3. Below SMALL_ANGLE the closed forms lose
digits to cancellation and their Taylor series (accurate to ~1e-16 there) replace them.
"""

from __future__ import annotations

import numba
import numpy as np

SMALL_ANGLE = 1e-4


@numba.njit(cache=True, inline="always")
def exp_coefficients(t2: float):
    """(a, b, c) of Exp and Jr for the squared angle t2 = |theta|^2."""
    t = np.sqrt(t2)
    if t < SMALL_ANGLE:
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        c = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    else:
        # half-angle forms: 1 - cos t = 2 sin^2(t/2) has no cancellation near the switch-over
        sh = np.sin(0.5 * t)
        s = 2.0 * sh * np.cos(0.5 * t)
        a = s / t
        b = 2.0 * sh * sh / t2
        c = (t - s) / (t2 * t)
    return a, b, c


@numba.njit(cache=True)
def _exp_coefficients_into(t2, a, b, c):  # pragma: no cover (compiled)
    for i in range(t2.size):
        a[i], b[i], c[i] = exp_coefficients(t2[i])


def exp_coefficient_arrays(t2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a, b, c) of exp_coefficients for every squared angle of t2 (any shape). (Compiled loops over flat
    arrays, not numba.vectorize: a vectorised ufunc costs a tenth of a second to load from numba's cache,
    in every process that imports this module.)"""
    t2 = np.asarray(t2, dtype=np.float64)  # (0-d stays 0-d; ascontiguousarray would make it 1-d)
    a, b, c = (np.empty(t2.shape) for _ in range(3))
    _exp_coefficients_into(t2.reshape(-1), a.reshape(-1), b.reshape(-1), c.reshape(-1))
    return a, b, c


@numba.njit(cache=True, inline="always")
def exp_and_right_jacobian(tx, ty, tz, E, Jr):
    """E = Exp(theta) (eq. 3), Jr = Jr(theta) (eq. 8) into 3x3 arrays; returns the W^2 coefficient
    of Jr Jr^T (= I + (2c - b^2) W^2 + c^2 W^4, and W^4 = -t^2 W^2)."""
    t2 = tx * tx + ty * ty + tz * tz
    a, b, c = exp_coefficients(t2)
    # W^2 = theta theta^T - t^2 I
    th = (tx, ty, tz)
    for r in range(3):
        for q in range(3):
            w2 = th[r] * th[q] - (t2 if r == q else 0.0)
            E[r, q] = b * w2
            Jr[r, q] = c * w2
        E[r, r] += 1.0
        Jr[r, r] += 1.0
    # the W terms: E += a W, Jr -= b W
    E[0, 1] -= a * tz
    E[0, 2] += a * ty
    E[1, 0] += a * tz
    E[1, 2] -= a * tx
    E[2, 0] -= a * ty
    E[2, 1] += a * tx
    Jr[0, 1] += b * tz
    Jr[0, 2] -= b * ty
    Jr[1, 0] -= b * tz
    Jr[1, 2] += b * tx
    Jr[2, 0] += b * ty
    Jr[2, 1] -= b * tx
    return 2.0 * c - b * b - c * c * t2


@numba.njit(cache=True, inline="always")
def mat3_mul(A, B, out):
    """out = A @ B (3x3)."""
    for r in range(3):
        for q in range(3):
            out[r, q] = A[r, 0] * B[0, q] + A[r, 1] * B[1, q] + A[r, 2] * B[2, q]


@numba.njit(cache=True, inline="always")
def mat3_tmul(A, B, out):
    """out = A^T @ B (3x3)."""
    for r in range(3):
        for q in range(3):
            out[r, q] = A[0, r] * B[0, q] + A[1, r] * B[1, q] + A[2, r] * B[2, q]


@numba.njit(cache=True, inline="always")
def mat3_mult(A, B, out):
    """out = A @ B^T (3x3)."""
    for r in range(3):
        for q in range(3):
            out[r, q] = A[r, 0] * B[q, 0] + A[r, 1] * B[q, 1] + A[r, 2] * B[q, 2]


# Log reads the axis from the symmetric part of R above pi - NEAR_PI (see log_rotation).
NEAR_PI = 0.1


@numba.njit(cache=True, inline="always")
def jr_inverse_coefficient(t2: float) -> float:
    """d of Jr^-1(theta) = I + W/2 + d W^2 (eq. 9-10): 1/t^2 - (1 + cos t) / (2 t sin t), evaluated as
    1/t^2 - 1 / (2 t tan(t/2)) (no 0/0 near pi); singular at 2 pi only. Series below SMALL_ANGLE."""
    t = np.sqrt(t2)
    if t < SMALL_ANGLE:
        return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    return 1.0 / t2 - 1.0 / (2.0 * t * np.tan(0.5 * t))


@numba.njit(cache=True)
def _jr_inverse_coefficients_into(t2, d):  # pragma: no cover (compiled)
    for i in range(t2.size):
        d[i] = jr_inverse_coefficient(t2[i])


def jr_inverse_coefficient_array(t2: np.ndarray) -> np.ndarray:
    """jr_inverse_coefficient of every squared angle of t2 (any shape)."""
    t2 = np.asarray(t2, dtype=np.float64)  # (0-d stays 0-d; ascontiguousarray would make it 1-d)
    d = np.empty(t2.shape)
    _jr_inverse_coefficients_into(t2.reshape(-1), d.reshape(-1))
    return d


@numba.njit(cache=True, inline="always")
def log_rotation(R, out):
    """out = Log(R) (eq. 5-6), norm in [0, pi]. Three regimes: the series near identity, eq. 5 in
    the bulk (t / sin t times the skew part), and near pi the axis from the symmetric part
    (R + R^T)/2 - cos t I = (1 - cos t) a a^T, its sign from the skew part (continuous): t / sin t
    amplifies rounding in R by 1/sin t there (5e-13 at pi - 1e-3)."""
    cos_t = min(1.0, max(-1.0, (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5))
    sx = 0.5 * (R[2, 1] - R[1, 2])
    sy = 0.5 * (R[0, 2] - R[2, 0])
    sz = 0.5 * (R[1, 0] - R[0, 1])
    sin_t = np.sqrt(sx * sx + sy * sy + sz * sz)
    t = np.arctan2(sin_t, cos_t)  # better conditioned than arccos near 0 and pi
    if t < SMALL_ANGLE:
        f = 1.0 + t * t / 6.0 + 7.0 * t ** 4 / 360.0
    elif t <= np.pi - NEAR_PI:
        f = t / np.sin(t)
    else:
        # a a^T = ((R + R^T)/2 - cos t I) / (1 - cos t): the column of the largest diagonal entry
        best, col = -1.0, 0
        for q in range(3):
            m = (R[q, q] - cos_t) / (1.0 - cos_t)
            if m > best:
                best, col = m, q
        ax = np.empty(3)
        for r in range(3):
            ax[r] = (0.5 * (R[r, col] + R[col, r]) - (cos_t if r == col else 0.0)) / (1.0 - cos_t)
        n = np.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        sign = ax[0] * sx + ax[1] * sy + ax[2] * sz
        s = t / n if sign >= 0 else -t / n
        out[0], out[1], out[2] = s * ax[0], s * ax[1], s * ax[2]
        return
    out[0], out[1], out[2] = f * sx, f * sy, f * sz


@numba.njit(cache=True)
def _log_rotations_into(R, out):  # pragma: no cover (compiled)
    for i in range(R.shape[0]):
        log_rotation(R[i], out[i])


def log_rotations(R: np.ndarray) -> np.ndarray:
    """log_rotation of every rotation of R (..., 3, 3): (..., 3)."""
    R = np.asarray(R, dtype=np.float64)
    out = np.empty(R.shape[:-1])
    _log_rotations_into(R.reshape(-1, 3, 3), out.reshape(-1, 3))
    return out
