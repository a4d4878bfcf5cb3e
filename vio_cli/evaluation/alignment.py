"""Aligning an estimate to the ground truth: Umeyama (evo) for se3/sim3, and the 4-DoF
position + yaw alignment that evo lacks (the right one for VIO, whose roll and pitch are
observable from gravity, while position and yaw are not)."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from evo.core import lie_algebra as lie
from evo.core.geometry import GeometryException
from evo.core.trajectory import PoseTrajectory3D

from vio_cli.geometry import so3
from vio_cli.geometry.rigid import rotation_z
from vio_cli.io.errors import InputError


@dataclass(frozen=True, eq=False)
class Alignment:
    """x_aligned = s R x + t for positions, R R_est for orientations."""

    method: str
    R: np.ndarray
    t: np.ndarray
    s: float = 1.0

    @property
    def yaw_deg(self) -> float:
        return float(np.degrees(so3.yaw_pitch_roll(self.R)[0]))

    def as_dict(self) -> dict:
        return {"method": self.method, "rotation": self.R.tolist(), "translation_m": self.t.tolist(),
                "scale": float(self.s), "yaw_deg": self.yaw_deg}

    def apply(self, traj: PoseTrajectory3D) -> PoseTrajectory3D:
        out = copy.deepcopy(traj)
        if self.s != 1.0:
            out.scale(self.s)  # evo's order for sim3: scale, then the rigid transform
        if self.method != "none":
            out.transform(lie.se3(self.R, self.t))
        return out


def posyaw_alignment(p_est: np.ndarray, p_gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation about z and translation minimising sum |Rz(theta) p_est + t - p_gt|^2 (closed form).

    With centred points e, g, the cost is minimal where d/dtheta of
    sum g^T Rz e = cos(theta) sum(gx ex + gy ey) + sin(theta) sum(gy ex - gx ey) vanishes.
    (The same solution as rpg_trajectory_evaluation's yaw-only Umeyama.)
    """
    p_est = np.asarray(p_est, float)
    p_gt = np.asarray(p_gt, float)
    mu_e, mu_g = p_est.mean(axis=0), p_gt.mean(axis=0)
    e, g = p_est - mu_e, p_gt - mu_g
    theta = np.arctan2(np.sum(g[:, 1] * e[:, 0] - g[:, 0] * e[:, 1]), np.sum(g[:, 0] * e[:, 0] + g[:, 1] * e[:, 1]))
    R = rotation_z(theta)
    return R, mu_g - R @ mu_e


def best_yaw_between(R_est: np.ndarray, R_gt: np.ndarray) -> np.ndarray:
    """Rotation about z bringing the heading of R_est (..., 3, 3) closest to R_gt (rpg's get_best_yaw):
    maximises trace(Rz R_est R_gt^T)."""
    C = R_gt @ np.swapaxes(R_est, -1, -2)  # want Rz ~ C
    return rotation_z(np.arctan2(C[..., 1, 0] - C[..., 0, 1], C[..., 0, 0] + C[..., 1, 1]))


def fit_alignment(est: PoseTrajectory3D, gt: PoseTrajectory3D, method: str, source: str | None = None) -> Alignment:
    """The transform aligning the (associated) estimate to the ground truth."""
    if method == "none":
        return Alignment("none", np.eye(3), np.zeros(3), 1.0)
    if method == "posyaw":
        R, t = posyaw_alignment(est.positions_xyz, gt.positions_xyz)
        return Alignment("posyaw", R, t, 1.0)
    if method in ("se3", "sim3"):
        probe = copy.deepcopy(est)
        try:
            R, t, s = probe.align(gt, correct_scale=(method == "sim3"))
        except GeometryException as exc:
            raise InputError(source, f"{method} alignment failed: {exc}") from None
        return Alignment(method, np.asarray(R), np.asarray(t), float(s) if method == "sim3" else 1.0)
    raise ValueError(f"unknown alignment {method!r}")
