"""What `vio evaluate` compares: an estimate (poses, and optionally states, covariances, timing)
and a ground truth, both as evo trajectories with timestamps in seconds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from evo.core.trajectory import PoseTrajectory3D

from vio_cli.geometry.quaternion import rotation_to_quat_wxyz


@dataclass(frozen=True, eq=False)
class States:
    """Per-pose velocity (world frame) and IMU biases, at times t_s (seconds)."""

    t_s: np.ndarray
    v: np.ndarray  # (N,3) m/s
    bg: np.ndarray  # (N,3) rad/s
    ba: np.ndarray  # (N,3) m/s^2


@dataclass(frozen=True, eq=False)
class PoseCovariances:
    """Marginal 6x6 pose covariances per keyframe, in the body frame, rotation block first.

    The tangent space of the retraction (21) (GTSAM's Pose3 convention): the true pose is
    (R Exp(dphi), p + R dp) with [dphi, dp] ~ N(0, cov).
    """

    t_s: np.ndarray
    cov: np.ndarray  # (N,6,6)
    # the pose estimates these covariances belong to, one per row (None: the estimate's trajectory);
    # e.g. each keyframe's real-time estimate, while the trajectory is the smoothed one
    poses: PoseTrajectory3D | None = None


@dataclass(frozen=True, eq=False)
class Timing:
    """Per-keyframe optimizer updates: timing.csv of `vio optimize`."""

    keyframe: np.ndarray
    t_s: np.ndarray
    num_factors: np.ndarray
    update_ms: np.ndarray


@dataclass(frozen=True, eq=False)
class Estimate:
    trajectory: PoseTrajectory3D
    label: str
    source: str
    states: States | None = None
    covariances: PoseCovariances | None = None
    timing: Timing | None = None
    notes: tuple[str, ...] = ()  # what the reader detected (e.g. nanosecond timestamps)


@dataclass(frozen=True, eq=False)
class GroundTruthTrajectory:
    trajectory: PoseTrajectory3D
    source: str
    states: States | None = None
    notes: tuple[str, ...] = ()


def pose_trajectory(t_s: np.ndarray, p: np.ndarray, R: np.ndarray, name: str = "") -> PoseTrajectory3D:
    return PoseTrajectory3D(positions_xyz=np.asarray(p, float), orientations_quat_wxyz=rotation_to_quat_wxyz(R),
                            timestamps=np.asarray(t_s, float), name=name)


def as_pose_trajectory(obj) -> PoseTrajectory3D:
    """Accept an evo trajectory, an Estimate/GroundTruthTrajectory, a TumTrajectory (t_s, p, R) or
    a EuRoC GroundTruth (t_ns, p, q_wxyz), so that other stages can call the metrics directly."""
    if isinstance(obj, PoseTrajectory3D):
        return obj
    if isinstance(obj, (Estimate, GroundTruthTrajectory)):
        return obj.trajectory
    if hasattr(obj, "t_s") and hasattr(obj, "R"):
        return pose_trajectory(obj.t_s, obj.p, obj.R)
    if hasattr(obj, "t_ns") and hasattr(obj, "q_wxyz"):
        return PoseTrajectory3D(positions_xyz=np.asarray(obj.p, float), orientations_quat_wxyz=np.asarray(obj.q_wxyz),
                                timestamps=np.asarray(obj.t_ns, np.int64) * 1e-9)
    raise TypeError(f"cannot use {type(obj).__name__} as a trajectory (need timestamps, positions, rotations)")


def rotations(traj: PoseTrajectory3D) -> np.ndarray:
    """(N,3,3) rotation matrices of an evo trajectory."""
    return np.asarray(traj.poses_se3)[:, :3, :3]
