"""Errors of the non-pose states (velocity, IMU biases) and optimizer timing statistics."""

from __future__ import annotations

import numpy as np

from vio_cli.evaluation.alignment import Alignment
from vio_cli.evaluation.data import States, Timing
from vio_cli.evaluation.statistics import summary


def _interp(t_query: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_query, t, x[:, k]) for k in range(x.shape[1])], axis=1)


def state_errors(est: States, gt: States, alignment: Alignment, max_diff_s: float) -> dict | None:
    """Velocity and bias errors at the estimate's state times inside the ground truth's span
    (the ground truth, 200 Hz in EuRoC, is interpolated linearly). Biases are body-frame
    quantities and need no alignment; velocities are rotated (and scaled) like the positions."""
    keep = (est.t_s >= gt.t_s[0] - max_diff_s) & (est.t_s <= gt.t_s[-1] + max_diff_s)
    if keep.sum() == 0:
        return None
    t = est.t_s[keep]
    dv = alignment.s * est.v[keep] @ alignment.R.T - _interp(t, gt.t_s, gt.v)
    dbg = est.bg[keep] - _interp(t, gt.t_s, gt.bg)
    dba = est.ba[keep] - _interp(t, gt.t_s, gt.ba)
    return {
        "num_states": int(keep.sum()),
        "velocity_rmse_m_s": summary(np.linalg.norm(dv, axis=1))["rmse"],
        "gyro_bias_rmse_rad_s": summary(np.linalg.norm(dbg, axis=1))["rmse"],
        "acc_bias_rmse_m_s2": summary(np.linalg.norm(dba, axis=1))["rmse"],
        "gyro_bias_rmse_per_axis_rad_s": np.sqrt(np.mean(dbg ** 2, axis=0)).tolist(),
        "acc_bias_rmse_per_axis_m_s2": np.sqrt(np.mean(dba ** 2, axis=0)).tolist(),
        "gyro_bias_final_error_rad_s": dbg[-1].tolist(),
        "acc_bias_final_error_m_s2": dba[-1].tolist(),
    }


def timing_metrics(timing: Timing) -> dict:
    """Update time per keyframe (the paper's Fig. 16) and the factor count."""
    out = {"num_updates": int(len(timing.update_ms)), "update_ms": summary(timing.update_ms),
           "num_factors": summary(timing.num_factors)}
    out["update_ms"]["p95"] = float(np.percentile(timing.update_ms, 95)) if len(timing.update_ms) else None
    out["update_ms"]["total_s"] = float(np.sum(timing.update_ms) / 1000.0)
    return out
