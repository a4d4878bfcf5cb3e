"""What `vio evaluate` compares: an estimate (poses, and optionally states, covariances, timing)
and a ground truth, their poses as evo trajectories with timestamps in seconds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from evo.core.trajectory import PoseTrajectory3D

from vio_cli.data import GroundTruth, PoseCovariances, Trajectory, UpdateTimes
from vio_cli.geometry.quaternion import rotation_to_quat_wxyz


@dataclass(frozen=True, eq=False)
class Estimate:
    trajectory: PoseTrajectory3D
    label: str
    source: str
    states: GroundTruth | None = None  # velocities and biases (a `vio optimize` folder's states.csv)
    covariances: PoseCovariances | None = None  # marginal pose covariances, body frame
    # the pose estimates the covariances belong to, one per row (None: the trajectory's); e.g. each
    # keyframe's real-time estimate, while the trajectory is the smoothed one
    covariance_poses: PoseTrajectory3D | None = None
    timing: UpdateTimes | None = None
    notes: tuple[str, ...] = ()  # what the reader detected (e.g. nanosecond timestamps)
    initial_state: dict | None = None  # how a `vio optimize` run started (its run.yaml's initial_state)


@dataclass(frozen=True, eq=False)
class GroundTruthTrajectory:
    trajectory: PoseTrajectory3D
    source: str
    states: GroundTruth | None = None
    notes: tuple[str, ...] = ()


def pose_trajectory(t_s: np.ndarray, p: np.ndarray, R: np.ndarray, name: str = "") -> PoseTrajectory3D:
    return PoseTrajectory3D(positions_xyz=np.asarray(p, float), orientations_quat_wxyz=rotation_to_quat_wxyz(R),
                            timestamps=np.asarray(t_s, float), name=name)


def as_pose_trajectory(obj) -> PoseTrajectory3D:
    """Accept an evo trajectory, an Estimate/GroundTruthTrajectory, a vio_cli.data.Trajectory or
    GroundTruth, so that other stages can call the metrics directly."""
    if isinstance(obj, PoseTrajectory3D):
        return obj
    if isinstance(obj, (Estimate, GroundTruthTrajectory)):
        return obj.trajectory
    if isinstance(obj, Trajectory):
        return pose_trajectory(obj.t_s, obj.p, obj.R)
    if isinstance(obj, GroundTruth):
        return PoseTrajectory3D(positions_xyz=np.asarray(obj.p, float), orientations_quat_wxyz=np.asarray(obj.q_wxyz),
                                timestamps=np.asarray(obj.t_ns, np.int64) * 1e-9)
    raise TypeError(f"cannot use {type(obj).__name__} as a trajectory (need timestamps, positions, rotations)")


def rotations(traj: PoseTrajectory3D) -> np.ndarray:
    """(N,3,3) rotation matrices of an evo trajectory."""
    return np.asarray(traj.poses_se3)[:, :3, :3]
