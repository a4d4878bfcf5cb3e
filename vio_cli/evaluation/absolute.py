"""Absolute trajectory error (ATE) after alignment, computed by evo's APE metric."""

from __future__ import annotations

import numpy as np
from evo.core.metrics import APE, PoseRelation
from evo.core.trajectory import PoseTrajectory3D

from vio_cli.evaluation.alignment import fit_alignment
from vio_cli.evaluation.association import associate
from vio_cli.evaluation.data import as_pose_trajectory
from vio_cli.evaluation.statistics import sample_statistics
from vio_cli.geometry import so3


def ate_errors(est_aligned: PoseTrajectory3D, gt: PoseTrajectory3D) -> tuple[np.ndarray, np.ndarray]:
    """Per-pose translation error (m) and rotation angle error (deg) of two associated trajectories.

    evo's APE gives the error poses E = inv(P) Q; their angle |Log(R_E)| is what evo's
    rotation_angle_deg reports, taken here with the vectorised Log (evo's is per pose, 0.3 ms each).
    """
    trans = APE(PoseRelation.translation_part)
    trans.process_data((gt, est_aligned))
    full = APE(PoseRelation.full_transformation)
    full.process_data((gt, est_aligned))
    rot = np.degrees(np.linalg.norm(so3.log(np.asarray(full.E)[:, :3, :3]), axis=1))
    return np.asarray(trans.error), rot


def ate_summary(trans: np.ndarray, rot: np.ndarray) -> dict:
    """The ATE statistics of per-pose translation (m) and rotation (deg) errors."""
    t, r = sample_statistics(trans), sample_statistics(rot)
    out = {f"trans_{k}_m": t[k] for k in ("rmse", "mean", "median", "max", "std")}
    out.update({f"rot_{k}_deg": r[k] for k in ("rmse", "mean", "median", "max")})
    return out


def absolute_trajectory_error(est_traj, gt_traj, align: str = "posyaw", max_diff_s: float = 0.01,
                              association: str = "interpolate") -> dict:
    """ATE of an estimate against a ground truth (any trajectory type `as_pose_trajectory` accepts).

    The two are associated in time (within max_diff_s), aligned (posyaw, se3, sim3 or none) and
    compared pose by pose. Returns trans_rmse_m/mean/median/max/std, rot_rmse_deg/mean/median/max,
    num_poses and the alignment.
    """
    est, gt = as_pose_trajectory(est_traj), as_pose_trajectory(gt_traj)
    pair = associate(est, gt, association, max_diff_s)
    alignment = fit_alignment(pair.est, pair.gt, align)
    out = ate_summary(*ate_errors(alignment.apply(pair.est), pair.gt))
    out["num_poses"] = pair.num_poses
    out["alignment"] = alignment.as_dict()
    return out
