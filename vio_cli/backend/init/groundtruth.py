"""--init groundtruth: the dataset's ground truth at the first keyframe (studies: what an estimator
that was told the truth does; `auto` never takes it). Where the ground truth has no biases (a
motion-capture pose track, EuRoC's machine-hall sequences) and the IMU stands still there, the gyro bias
is the still period's, as --init static measures it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from vio_cli.backend.init.context import InitContext
from vio_cli.backend.init.state import InitialState
from vio_cli.backend.init.static import still_gyro_bias
from vio_cli.data import GroundTruth, interpolate_groundtruth
from vio_cli.imu.still import NotStill, still_period
from vio_cli.io.errors import InputError

NEEDS = ("groundtruth", "imu")

# the gyro bias sigma of the prior where the ground truth has no biases (written as zero: a motion-capture
# pose track, EuRoC's machine-hall sequences) and the IMU is not still at the first keyframe: a MEMS gyro's
# bias is up to a few 0.01 rad/s (EuRoC's 0.08 in z), and a zero prior as tight as a known bias's
# (PRIOR_BIAS_GYRO_SIGMA, 5e-3) turns the attitude by 4 deg/s until the vision overrules it. On a still start
# the loose prior let the bias wander through the still keyframes, each update relinearising it (MH_03 from
# its still start: median update 15.4 ms against 7.8 ms from --init static): the still period's mean gyro
# is the bias there, to its prior's PRIOR_BIAS_GYRO_SIGMA
UNKNOWN_GYRO_BIAS_SIGMA = 0.1  # rad/s


def initial_state(context: InitContext) -> InitialState:
    ds = context.dataset
    gt_file = ds.file("groundtruth")
    if not ds.has_groundtruth():
        raise InputError(gt_file, "--init groundtruth needs the dataset's ground truth (file not found); "
                                  "use --init auto (static on a still start, else visual-inertial)")
    state = state_at(ds.groundtruth(), context.t_ns, gt_file, context.cfg.prior.bias_acc_sigma)
    if state.bias_sigmas is None or context.imu is None:  # the ground truth knows the biases
        return state
    period = still_period(context.imu, context.t_ns, context.cfg.static_init)
    if isinstance(period, NotStill):
        return state
    return replace(state, bias_gyro=still_gyro_bias(context.imu, period), bias_sigmas=None,
                   reason="--init groundtruth asked for; the gyro bias from the still period (the ground truth "
                          "has none)")


def state_at(gt: GroundTruth, t_ns: int, path: str | Path | None = None, acc_bias_sigma: float = 0.1) -> InitialState:
    """The ground truth (body = IMU frame) interpolated at t_ns: linear in p, v, biases and
    geodesic in rotation (R_a Exp(s Log(R_a^T R_b))). A ground truth without biases (all zero) gets a
    loose gyro bias prior (UNKNOWN_GYRO_BIAS_SIGMA; the accelerometer's stays acc_bias_sigma)."""
    if len(gt) == 0 or t_ns < gt.t_ns[0] or t_ns > gt.t_ns[-1]:
        raise InputError(path, f"ground truth does not cover the first keyframe (t = {t_ns} ns)")
    at = interpolate_groundtruth(gt, [t_ns])
    unknown = not (np.any(gt.bg) or np.any(gt.ba))
    return InitialState(int(t_ns), at.R[0], at.p[0], at.v[0], at.bg[0], at.ba[0], "groundtruth",
                        bias_sigmas=(acc_bias_sigma, UNKNOWN_GYRO_BIAS_SIGMA) if unknown else None)
