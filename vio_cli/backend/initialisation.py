"""The first keyframe's state: from the ground truth (studies), from a still period (--init static),
or from the visual-inertial initialiser (--init visual-inertial, backend.vi_init: a moving start)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.data import CameraSensor, GroundTruth, ImuSamples, Preintegrated, Tracks, interpolate_groundtruth
from vio_cli.geometry.rigid import gravity_aligned_rotation
from vio_cli.imu.config import StaticInitConfig
from vio_cli.imu.still import still_period
from vio_cli.io.errors import InputError


@dataclass(frozen=True)
class InitialState:
    t_ns: int
    R: np.ndarray  # (3,3) R_WB
    p: np.ndarray
    v: np.ndarray
    bias_gyro: np.ndarray
    bias_acc: np.ndarray
    source: str  # "groundtruth" | "static" | "visual-inertial"
    still_from_ns: int | None = None  # the still period used (static only)
    still_to_ns: int | None = None
    # the prior's covariance where the initialiser gives one (visual-inertial), replacing the
    # config's prior sigmas: pose (6,6) on the Pose3 tangent [rotation (body axes), position], and
    # velocity (3,3) in the world frame
    pose_covariance: np.ndarray | None = None
    velocity_covariance: np.ndarray | None = None
    start_keyframe: int = 0  # index of this keyframe among the tracks' keyframes (earlier ones dropped)
    details: dict | None = None  # what the initialiser found (run.yaml)


def groundtruth_state(gt: GroundTruth, t_ns: int, path: str | Path | None = None) -> InitialState:
    """The ground truth (body = IMU frame) interpolated at t_ns: linear in p, v, biases and
    geodesic in rotation (R_a Exp(s Log(R_a^T R_b)))."""
    if len(gt) == 0 or t_ns < gt.t_ns[0] or t_ns > gt.t_ns[-1]:
        raise InputError(path, f"ground truth does not cover the first keyframe (t = {t_ns} ns)")
    at = interpolate_groundtruth(gt, [t_ns])
    return InitialState(int(t_ns), at.R[0], at.p[0], at.v[0], at.bg[0], at.ba[0], "groundtruth")


def static_state(imu: ImuSamples, t_ns: int, cfg: StaticInitConfig, path: str | Path | None = None) -> InitialState:
    """Roll, pitch and gyro bias from the still period around t_ns; yaw, position, velocity 0.

    The accelerometer bias is left at 0: at rest it is indistinguishable from a tilt.
    """
    try:
        i0, i1 = still_period(imu, t_ns, cfg, path)
    except InputError as exc:
        raise InputError(path, f"--init static: the IMU is not still at the first keyframe (t = {t_ns} ns): "
                               f"{exc.problem}; a moving start needs --init visual-inertial "
                               f"(or --init groundtruth)") from None
    t = imu.t_ns
    acc_mean = imu.acc[i0:i1].mean(axis=0)
    return InitialState(int(t_ns), gravity_aligned_rotation(acc_mean), np.zeros(3), np.zeros(3),
                        imu.gyro[i0:i1].mean(axis=0), np.zeros(3), "static", int(t[i0]), int(t[i1 - 1]))


def is_still_at(imu: ImuSamples, t_ns: int, cfg: StaticInitConfig) -> bool:
    """Whether the IMU stands still around t_ns (what --init static needs; `init: auto` asks)."""
    try:
        still_period(imu, t_ns, cfg)
    except InputError:
        return False
    return True


def visual_inertial_state(pre: Preintegrated, tracks: Tracks, camera: CameraSensor, cfg: OptimizeConfig,
                          path: str | Path | None = None, warn=lambda message: None) -> InitialState:
    """The state at the first keyframe of the first window the initialiser accepts (backend.vi_init),
    refined (vi_init.refine) by the back end's graph on that window (backend.vi_refine), with its
    covariance. InputError naming `path` (the tracks) when no window excites it."""
    from dataclasses import replace

    from vio_cli.backend.problem import BackendProblem, keyframe_range, keyframe_times, observations_per_keyframe
    from vio_cli.backend.vi_init import NotExcited, initialise_visual_inertial
    from vio_cli.backend.vi_refine import refine_window
    from vio_cli.imu.noise import ImuNoise

    said = set()

    def announce(start, reason):  # one line per kind of refusal, not one per window
        kind = reason.split(":")[0]
        if kind not in said:
            said.add(kind)
            warn(f"--init visual-inertial: waiting (window from keyframe {start}): {reason}")

    vi, prior = cfg.vi_init, cfg.prior
    keyframe_t_ns = keyframe_times(pre, str(path))
    observations = observations_per_keyframe(tracks, keyframe_t_ns, str(path))
    g = float(np.linalg.norm(pre.gravity))
    yaw_sigma = float(min(prior.rotation_sigma))
    # the refinement's graph: the back end's, with the gauge prior on the window's first state
    refine_cfg = replace(cfg, prior=replace(prior, bias_acc_sigma=vi.refine_bias_acc_sigma))
    # no dynamic outlier rejection there: from the linear solve's biased scale the reprojection errors
    # are large at first, and the factors rejected then would leave the window to the IMU alone
    refine_cfg = replace(refine_cfg, vision=replace(cfg.vision, dynamic_outlier_rejection_threshold=-1.0))
    noise = ImuNoise.from_array(pre.noise)

    def refine(start, R_WB, p_WB, v_WB, bias_gyro, bias_acc, rotation_cov_W):
        pose_cov = np.zeros((6, 6))
        pose_cov[:3, :3] = R_WB[0].T @ rotation_cov_W @ R_WB[0]
        pose_cov[3:, 3:] = prior.position_sigma**2 * np.eye(3)
        gauge = InitialState(int(keyframe_t_ns[start]), R_WB[0], p_WB[0], v_WB[0], bias_gyro, bias_acc,
                             "visual-inertial", pose_covariance=pose_cov,
                             velocity_covariance=vi.refine_velocity_sigma**2 * np.eye(3))
        pre_w, tracks_w = keyframe_range(pre, tracks, start, start + vi.window_keyframes)
        problem = BackendProblem(pre=pre_w, tracks=tracks_w, camera=camera, noise=noise, initial=gauge)
        return refine_window(problem, refine_cfg, R_WB, p_WB, v_WB, bias_gyro, bias_acc, vi.refine_scale_grid)

    try:
        r = initialise_visual_inertial(pre, observations, keyframe_t_ns, vi, camera.K, np.asarray(camera.T_BS, float),
                                       g, yaw_sigma, announce, refine if vi.refine else None)
    except NotExcited as exc:
        raise InputError(path, f"--init visual-inertial: {exc}") from None
    # the prior: rotation (body axes: the right perturbation R Exp(d), d_W = R d_B), position, velocity
    rot_cov_B = r.R_WB.T @ r.rotation_cov_W @ r.R_WB
    pose_cov = np.zeros((6, 6))
    pose_cov[:3, :3] = rot_cov_B
    pose_cov[3:, 3:] = prior.position_sigma**2 * np.eye(3)
    details = {
        "start_keyframe": r.start, "window_keyframes": r.num_keyframes, "data_s": r.data_s, "waited_s": r.waited_s,
        "seconds": r.seconds, "gravity_body": [float(x) for x in r.gravity_body],
        "gravity_norm_before_refinement": r.gravity_norm_before_refinement, "scale": r.scale,
        "velocity_world": [float(x) for x in r.v_W], "velocity_body": [float(x) for x in r.R_WB.T @ r.v_W],
        "acc_bias_estimated": bool(np.any(r.bias_acc != 0)),
        "sigma_gravity_direction_deg": float(np.degrees(np.sqrt(np.trace(r.rotation_cov_W[:2, :2]) / 2))),
        "sigma_velocity": float(np.sqrt(np.trace(r.velocity_cov_W) / 3)),
        "sfm_reprojection_rms_px": r.sfm.reprojection_rms_px, "sfm_points": r.sfm.num_points,
        "sfm_parallax_px": r.sfm.parallax_px, "windows_refused": len(r.refusals),
        "reference_t_ns": int(keyframe_t_ns[r.start + r.sfm.reference]),
        "linear_scale": r.linear_scale,
    }
    if r.refinement is not None:
        details["refinement"] = r.refinement
    return InitialState(int(r.t_ns), r.R_WB, np.zeros(3), r.v_W, r.bias_gyro, r.bias_acc, "visual-inertial",
                        pose_covariance=pose_cov, velocity_covariance=r.velocity_cov_W, start_keyframe=r.start,
                        details=details)


def initialisation_errors(initial: InitialState, gt: GroundTruth, T_BC: np.ndarray | None = None) -> dict | None:
    """Errors of the initial state against the ground truth at its time: gravity direction (deg; in
    the body frame, yaw-free), velocity (m/s, in the body frame), biases, and for visual-inertial the
    scale (%: the estimated metric length of the SfM's reference baseline against the true distance of
    those two camera centres, cam0 pose T_BC in the body). None where the ground truth does not cover
    the time."""
    if len(gt) == 0 or initial.t_ns < gt.t_ns[0] or initial.t_ns > gt.t_ns[-1]:
        return None
    at = interpolate_groundtruth(gt, [initial.t_ns])
    up = np.array([0.0, 0.0, 1.0])
    g_est, g_true = initial.R.T @ up, at.R[0].T @ up
    v_est, v_true = initial.R.T @ initial.v, at.R[0].T @ at.v[0]
    out = {"gravity_direction_error_deg": float(np.degrees(np.arccos(np.clip(g_est @ g_true, -1.0, 1.0)))),
           "velocity_error_m_s": float(np.linalg.norm(v_est - v_true)),
           "bias_gyro_error": float(np.linalg.norm(initial.bias_gyro - at.bg[0])),
           "bias_acc_error": float(np.linalg.norm(initial.bias_acc - at.ba[0]))}
    d = initial.details or {}
    if initial.source == "visual-inertial" and T_BC is not None and gt.t_ns[-1] >= d["reference_t_ns"]:
        ends = interpolate_groundtruth(gt, [initial.t_ns, d["reference_t_ns"]])
        centres = ends.p + np.einsum("kij,j->ki", ends.R, np.asarray(T_BC, float)[:3, 3])
        out["scale_error_percent"] = float(100 * (d["scale"] / np.linalg.norm(centres[1] - centres[0]) - 1))
    return out
