"""The preintegrated IMU factor: bias correction (eq. 44), prediction (eq. 38), the residual
of eq. 45 and its analytic Jacobians (App. C, eq. 70-81).

Conventions (the paper's, and what `vio optimize` wraps in a gtsam.CustomFactor):

* residual order r = [r_dR, r_dv, r_dp] (paper), NOT GTSAM's ImuFactor order [rot, pos, vel];
* pose tangent [dphi, dp] with the retraction of eq. 21 / 70: (R Exp(dphi), p + R dp).
  GTSAM's Pose3 retract (ChartAtOrigin, Expmap or Cayley) gives (R Exp(dphi), p + R J(dphi) dp)
  with J(0) = I, i.e. the same map to first order, so these Jacobians are also the Jacobians
  w.r.t. gtsam.Pose3 tangent vectors at the linearisation point;
* velocity v + dv in the world frame (a plain gtsam Vector3 variable, not NavState);
* biases additive: b + db, and the bias update of eq. 44 is delta_b = b_i - pre.bias_*[k]
  (the estimate the integration used).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.data import Preintegrated
from vio_cli.geometry import so3


@dataclass(frozen=True)
class ImuResidual:
    """Residual of eq. 45 and its Jacobians w.r.t. the lifted variables of eq. 70."""

    r: np.ndarray  # (9,) [r_dR, r_dv, r_dp]
    J_pose_i: np.ndarray  # (9, 6) w.r.t. [dphi_i, dp_i]
    J_vel_i: np.ndarray  # (9, 3)
    J_pose_j: np.ndarray  # (9, 6) w.r.t. [dphi_j, dp_j]
    J_vel_j: np.ndarray  # (9, 3)
    J_bias_gyro: np.ndarray  # (9, 3)
    J_bias_acc: np.ndarray  # (9, 3)


def _bias_deltas(pre: Preintegrated, k: int, bias_gyro, bias_acc):
    dbg = np.asarray(bias_gyro, dtype=float) - pre.bias_gyro[k]
    dba = np.asarray(bias_acc, dtype=float) - pre.bias_acc[k]
    return dbg, dba


def _corrected(pre: Preintegrated, k: int, dbg: np.ndarray, dba: np.ndarray):
    """eq. 44 for bias deltas (dbg, dba); also returns phi_b = dR_dbg dbg (needed by eq. 80)."""
    phi_b = pre.dR_dbg[k] @ dbg
    dR = pre.dR[k] @ so3.exp(phi_b)
    dv = pre.dv[k] + pre.dv_dbg[k] @ dbg + pre.dv_dba[k] @ dba
    dp = pre.dp[k] + pre.dp_dbg[k] @ dbg + pre.dp_dba[k] @ dba
    return dR, dv, dp, phi_b


def correct_for_bias(pre: Preintegrated, k: int, bias_gyro, bias_acc):
    """First-order bias correction (eq. 44) of interval k from pre.bias_*[k] to the given bias.

    Returns (dR (3,3), dv (3,), dp (3,)).
    """
    dbg, dba = _bias_deltas(pre, k, bias_gyro, bias_acc)
    dR, dv, dp, _ = _corrected(pre, k, dbg, dba)
    return dR, dv, dp


def predict_state(pre: Preintegrated, k: int, R_i, p_i, v_i, bias_gyro=None, bias_acc=None):
    """State j from state i through the noise-free measurement model (eq. 38 solved for j).

    With no bias given, the stored measurement is used (the bias of the integration); with a
    bias, the measurement is first corrected to it (eq. 44). Returns (R_j, p_j, v_j).
    """
    bg = pre.bias_gyro[k] if bias_gyro is None else bias_gyro
    ba = pre.bias_acc[k] if bias_acc is None else bias_acc
    dR, dv, dp = correct_for_bias(pre, k, bg, ba)
    R_i = np.asarray(R_i, dtype=float)
    p_i = np.asarray(p_i, dtype=float)
    v_i = np.asarray(v_i, dtype=float)
    g = np.asarray(pre.gravity, dtype=float)
    dt = float(pre.dt[k])
    R_j = R_i @ dR
    v_j = v_i + g * dt + R_i @ dv
    p_j = p_i + v_i * dt + 0.5 * g * dt * dt + R_i @ dp
    return R_j, p_j, v_j


@dataclass(frozen=True)
class _ResidualTerms:
    """r and the intermediate quantities the Jacobians of App. C reuse."""

    r: np.ndarray
    r_dR: np.ndarray
    phi_b: np.ndarray  # dR_dbg @ delta b^g, the argument of E and J_r^b in eq. 80
    rot_v: np.ndarray  # R_i^T (v_j - v_i - g dt)
    rot_p: np.ndarray  # R_i^T (p_j - p_i - v_i dt - g dt^2 / 2)
    Ri_T_Rj: np.ndarray


def _residual_terms(pre, k, R_i, p_i, v_i, R_j, p_j, v_j, bias_gyro_i, bias_acc_i) -> _ResidualTerms:
    R_i = np.asarray(R_i, dtype=float)
    R_j = np.asarray(R_j, dtype=float)
    p_i = np.asarray(p_i, dtype=float)
    p_j = np.asarray(p_j, dtype=float)
    v_i = np.asarray(v_i, dtype=float)
    v_j = np.asarray(v_j, dtype=float)
    g = np.asarray(pre.gravity, dtype=float)
    dt = float(pre.dt[k])
    dbg, dba = _bias_deltas(pre, k, bias_gyro_i, bias_acc_i)
    dR, dv, dp, phi_b = _corrected(pre, k, dbg, dba)
    Ri_T_Rj = R_i.T @ R_j
    rot_v = R_i.T @ (v_j - v_i - g * dt)
    rot_p = R_i.T @ (p_j - p_i - v_i * dt - 0.5 * g * dt * dt)
    # eq. 45
    r_dR = so3.log(dR.T @ Ri_T_Rj)
    r = np.concatenate([r_dR, rot_v - dv, rot_p - dp])
    return _ResidualTerms(r, r_dR, phi_b, rot_v, rot_p, Ri_T_Rj)


def imu_residual(pre: Preintegrated, k: int, R_i, p_i, v_i, R_j, p_j, v_j, bias_gyro_i, bias_acc_i) -> np.ndarray:
    """Residual of eq. 45, r = [r_dR, r_dv, r_dp] (9,), including the bias update of eq. 44."""
    return _residual_terms(pre, k, R_i, p_i, v_i, R_j, p_j, v_j, bias_gyro_i, bias_acc_i).r


def imu_residual_jacobians(pre: Preintegrated, k: int, R_i, p_i, v_i, R_j, p_j, v_j, bias_gyro_i,
                           bias_acc_i) -> ImuResidual:
    """Residual of eq. 45 with its analytic Jacobians (App. C, eq. 71-81)."""
    t = _residual_terms(pre, k, R_i, p_i, v_i, R_j, p_j, v_j, bias_gyro_i, bias_acc_i)
    R_i = np.asarray(R_i, dtype=float)
    dt = float(pre.dt[k])
    I3 = np.eye(3)
    Jr_inv = so3.right_jacobian_inverse(t.r_dR)

    J_pose_i = np.zeros((9, 6))
    J_pose_j = np.zeros((9, 6))
    J_vel_i = np.zeros((9, 3))
    J_vel_j = np.zeros((9, 3))
    J_bg = np.zeros((9, 3))
    J_ba = np.zeros((9, 3))

    # r_dR (eq. 78-80): d/dphi_i = -Jr^-1(r) R_j^T R_i, d/dphi_j = Jr^-1(r),
    # d/dbg = -Jr^-1(r) Exp(r)^T Jr(phi_b) dR_dbg
    J_pose_i[0:3, 0:3] = -Jr_inv @ t.Ri_T_Rj.T
    J_pose_j[0:3, 0:3] = Jr_inv
    J_bg[0:3] = -Jr_inv @ so3.exp(t.r_dR).T @ so3.right_jacobian(t.phi_b) @ pre.dR_dbg[k]

    # r_dv (eq. 75-77)
    J_pose_i[3:6, 0:3] = so3.hat(t.rot_v)
    J_vel_i[3:6] = -R_i.T
    J_vel_j[3:6] = R_i.T
    J_bg[3:6] = -pre.dv_dbg[k]
    J_ba[3:6] = -pre.dv_dba[k]

    # r_dp (eq. 71-74)
    J_pose_i[6:9, 0:3] = so3.hat(t.rot_p)
    J_pose_i[6:9, 3:6] = -I3
    J_vel_i[6:9] = -R_i.T * dt
    J_pose_j[6:9, 3:6] = t.Ri_T_Rj
    J_bg[6:9] = -pre.dp_dbg[k]
    J_ba[6:9] = -pre.dp_dba[k]

    return ImuResidual(t.r, J_pose_i, J_vel_i, J_pose_j, J_vel_j, J_bg, J_ba)
