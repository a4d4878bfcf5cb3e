"""Errors of the non-pose states (velocity, IMU biases) and optimizer timing statistics."""

from __future__ import annotations

import numpy as np

from vio_cli.data import GroundTruth, UpdateTimes, interpolate_groundtruth
from vio_cli.evaluation.alignment import Alignment
from vio_cli.evaluation.statistics import sample_statistics


def state_errors(est: GroundTruth, gt: GroundTruth, alignment: Alignment, max_diff_s: float) -> dict | None:
    """Velocity and bias errors at the estimate's state times inside the ground truth's span, widened
    by max_diff_s (the ground truth, 200 Hz in EuRoC, is interpolated linearly, and held at its ends).
    Biases are body-frame quantities and need no alignment; velocities are rotated (and scaled) like
    the positions."""
    margin = int(round(max_diff_s * 1e9))
    keep = (est.t_ns >= gt.t_ns[0] - margin) & (est.t_ns <= gt.t_ns[-1] + margin)
    if keep.sum() == 0:
        return None
    at = interpolate_groundtruth(gt, np.clip(est.t_ns[keep], gt.t_ns[0], gt.t_ns[-1]))
    dv = alignment.s * est.v[keep] @ alignment.R.T - at.v
    dbg = est.bg[keep] - at.bg
    dba = est.ba[keep] - at.ba
    return {
        "num_states": int(keep.sum()),
        "velocity_rmse_m_s": sample_statistics(np.linalg.norm(dv, axis=1))["rmse"],
        "gyro_bias_rmse_rad_s": sample_statistics(np.linalg.norm(dbg, axis=1))["rmse"],
        "acc_bias_rmse_m_s2": sample_statistics(np.linalg.norm(dba, axis=1))["rmse"],
        "gyro_bias_rmse_per_axis_rad_s": np.sqrt(np.mean(dbg ** 2, axis=0)).tolist(),
        "acc_bias_rmse_per_axis_m_s2": np.sqrt(np.mean(dba ** 2, axis=0)).tolist(),
        "gyro_bias_final_error_rad_s": dbg[-1].tolist(),
        "acc_bias_final_error_m_s2": dba[-1].tolist(),
    }


def timing_metrics(timing: UpdateTimes) -> dict:
    """Update time per keyframe (the paper's Fig. 16) and the factor count."""
    out = {"num_updates": int(len(timing.update_ms)), "update_ms": sample_statistics(timing.update_ms),
           "num_factors": sample_statistics(timing.num_factors)}
    out["update_ms"]["p95"] = float(np.percentile(timing.update_ms, 95)) if len(timing.update_ms) else None
    out["update_ms"]["total_s"] = float(np.sum(timing.update_ms) / 1000.0)
    out["initialisation_s"] = timing.initialisation_s  # None where timing.csv does not record it
    return out
