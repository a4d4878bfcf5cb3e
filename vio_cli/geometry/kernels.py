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


@numba.vectorize(["float64(float64)"], cache=True)
def exp_coefficient_a(t2):  # pragma: no cover (compiled)
    return exp_coefficients(t2)[0]


@numba.vectorize(["float64(float64)"], cache=True)
def exp_coefficient_b(t2):  # pragma: no cover (compiled)
    return exp_coefficients(t2)[1]


@numba.vectorize(["float64(float64)"], cache=True)
def exp_coefficient_c(t2):  # pragma: no cover (compiled)
    return exp_coefficients(t2)[2]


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
