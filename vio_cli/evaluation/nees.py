"""Consistency: the normalized estimation error squared (NEES), eq. 56-58.

The pose error (eq. 57) is expressed in the body frame, in the tangent space of the retraction (21)
that the covariance lives in: the true pose is (R Exp(dphi), p + R dp), so
    dphi = Log(R_est^T R_gt),  dp = R_est^T (p_gt - p_est).
(Eq. 57 writes the position part as R_est^T (p_est - p_gt); the sign only matters for the
rotation-position cross-covariance, and the sign used here is the one of the retraction (21).)
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from vio_cli.geometry import so3

# the blocks of the 6-vector [dphi, dp] (rotation first) whose NEES is reported
BLOCKS = {"pose": slice(0, 6), "rotation": slice(0, 3), "position": slice(3, 6)}


def pose_errors(R_est: np.ndarray, p_est: np.ndarray, R_gt: np.ndarray, p_gt: np.ndarray) -> np.ndarray:
    """(N,6) errors [dphi, dp] of eq. 57, body frame."""
    Rt = np.swapaxes(R_est, -1, -2)
    dphi = so3.log(Rt @ R_gt)
    dp = np.einsum("nij,nj->ni", Rt, p_gt - p_est)
    return np.hstack([dphi, dp])


def nees(errors: np.ndarray, cov: np.ndarray) -> dict[str, np.ndarray]:
    """eta_k = eps_k^T Sigma_k^-1 eps_k (eq. 56) for the pose, rotation and position blocks."""
    out = {}
    for name, b in BLOCKS.items():
        e = errors[:, b]
        S = cov[:, b, b]
        out[name] = np.einsum("ni,ni->n", e, np.linalg.solve(S, e[..., None])[..., 0])
    return out


def acceptance_band(dof: int, num_runs: int, tail_probability: float = 0.025) -> tuple[float, float]:
    """Two-sided chi-square acceptance region of the average NEES (eq. 58) over num_runs runs:
    N * mean_eta ~ chi2(dof * N) for a consistent estimator ([63] p. 234-235)."""
    n = dof * num_runs
    return (float(chi2.ppf(tail_probability, n) / num_runs), float(chi2.ppf(1.0 - tail_probability, n) / num_runs))


def average_nees(runs: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """eq. 58: the NEES of each block averaged over runs (all the same length)."""
    return {name: np.mean([r[name] for r in runs], axis=0) for name in BLOCKS}


def dof(block: str) -> int:
    s = BLOCKS[block]
    return s.stop - s.start
