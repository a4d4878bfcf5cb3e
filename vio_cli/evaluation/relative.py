"""The relative (odometry) error of the paper's Fig. 15, as rpg_trajectory_evaluation defines it
(the metric of [68]/KITTI): errors of sub-trajectories of given lengths, aligned at their start.

For each start pose i and length L, the end c is the pose whose ground-truth distance travelled
is closest to d_i + L, accepted within max_length_deviation * L (rpg uses 0.2 L). Unlike rpg,
starts without an accepted end are counted and reported, not dropped silently.

The estimate's sub-trajectory is aligned at its start (posyaw: translation + yaw, rpg's default for
VIO; se3: the full start pose), and the error of its end is E = inv(T_gt_rel) T_est_rel with both
relative poses taken from the ground-truth start frame: E = inv(T_gt,c) T'_est,c. Translation error
|t_E| (m and % of L), rotation angle |Log R_E|, and the yaw and roll/pitch (gravity direction) parts
of the error rotation in the world frame, R'_est,c R_gt,c^T = Rz(yaw) Ry(pitch) Rx(roll).
"""

from __future__ import annotations

import numpy as np

from vio_cli.evaluation.alignment import best_yaw_between
from vio_cli.evaluation.statistics import sample_statistics
from vio_cli.geometry import so3


def distances_travelled(p: np.ndarray) -> np.ndarray:
    """Accumulated path length at every pose (0 at the first)."""
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(step)])


def segment_ends(dist: np.ndarray, length: float, max_deviation: float) -> np.ndarray:
    """For every start i, the index c >= i whose distance is closest to dist[i] + length
    (the first such index on ties, as rpg), or -1 when none is within max_deviation * length."""
    target = dist + length
    n = len(dist)
    hi = np.searchsorted(dist, target, side="left")  # first index with dist >= target
    hi_c = np.clip(hi, 0, n - 1)
    lo = np.clip(hi - 1, 0, n - 1)
    lo = np.searchsorted(dist, dist[lo], side="left")  # first index of a plateau at that distance
    err_hi = np.where(hi < n, np.abs(dist[hi_c] - target), np.inf)
    err_lo = np.where(hi > 0, np.abs(dist[lo] - target), np.inf)
    best = np.where(err_lo <= err_hi, lo, hi_c)
    err = np.minimum(err_lo, err_hi)
    ok = (err < max_deviation * length) & (best >= np.arange(n))
    return np.where(ok, best, -1)


def segment_errors(p_est, R_est, p_gt, R_gt, length: float, max_deviation: float = 0.2,
                   align: str = "posyaw", dist: np.ndarray | None = None) -> dict:
    """Errors of every sub-trajectory of `length` metres: arrays trans_m, trans_percent, rot_deg,
    yaw_deg, gravity_deg (one entry per matched start), and the counts of starts."""
    if dist is None:
        dist = distances_travelled(p_gt)
    ends = segment_ends(dist, length, max_deviation)
    i = np.flatnonzero(ends >= 0)
    c = ends[i]
    if align == "posyaw":
        A = best_yaw_between(R_est[i], R_gt[i])  # yaw-only rotation aligning the start headings
    else:  # se3: the whole start orientation
        A = R_gt[i] @ np.swapaxes(R_est[i], 1, 2)
    # estimate end after the start alignment (positions: start on start)
    R_end = A @ R_est[c]
    p_end = np.einsum("nij,nj->ni", A, p_est[c] - p_est[i]) + p_gt[i]
    dp = p_end - p_gt[c]
    trans = np.linalg.norm(dp, axis=1)
    R_err = np.swapaxes(R_gt[c], 1, 2) @ R_end  # rotation of E = inv(T_gt,c) T'_est,c
    rot = np.degrees(np.linalg.norm(so3.log(R_err), axis=1))
    yaw, pitch, roll = so3.yaw_pitch_roll(R_end @ np.swapaxes(R_gt[c], 1, 2))  # the same error, world frame
    return {"length_m": float(length), "num_starts": int(len(dist)), "num_matched": int(len(i)),
            "num_unmatched": int(len(dist) - len(i)), "start_ids": i, "end_ids": c,
            "trans_m": trans, "trans_percent": trans / length * 100.0, "rot_deg": rot,
            "yaw_deg": np.degrees(np.abs(yaw)), "gravity_deg": np.degrees(np.hypot(pitch, roll))}


def segment_lengths(path_length_m: float, lengths_m, fractions) -> list[float]:
    """The given lengths, or fractions of the path length (rounded to cm; none when it hardly moves)."""
    if lengths_m:
        return [float(x) for x in lengths_m]
    return [L for L in (round(float(f) * path_length_m, 2) for f in fractions) if L > 0]


def relative_errors(p_est, R_est, p_gt, R_gt, lengths, max_deviation: float = 0.2,
                    align: str = "posyaw") -> list[dict]:
    """segment_errors for every length; one dict per length."""
    dist = distances_travelled(p_gt)
    return [segment_errors(p_est, R_est, p_gt, R_gt, L, max_deviation, align, dist) for L in lengths]


SERIES_KEYS = ("trans_m", "trans_percent", "rot_deg", "yaw_deg", "gravity_deg")


def relative_error_summary(seg: dict) -> dict:
    """The metrics.json entry of one segment length (statistics instead of the arrays)."""
    out = {k: seg[k] for k in ("length_m", "num_starts", "num_matched", "num_unmatched")}
    for k in SERIES_KEYS:
        out[k] = sample_statistics(seg[k])
    return out
