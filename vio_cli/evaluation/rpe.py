"""Relative pose error (RPE, TUM RGB-D benchmark) at a delta in frames, seconds or metres.

Pairs in frames and metres come from evo (metrics.id_pairs_from_delta, so the numbers equal
`evo_rpe --delta N --delta_unit f|m`); evo has no time delta, so pairs in seconds are found here.
The error of a pair is evo's RPE.rpe_base: E = inv(inv(Q_i) Q_j) inv(P_i) P_j; its angle |Log R_E|.
"""

from __future__ import annotations

import numpy as np
from evo.core.filters import FilterException
from evo.core.metrics import RPE, id_pairs_from_delta
from evo.core.trajectory import PoseTrajectory3D
from evo.core.units import Unit

from vio_cli.evaluation.statistics import sample_statistics
from vio_cli.geometry import so3


def time_pairs(t_s: np.ndarray, delta_s: float, rel_tol: float, all_pairs: bool) -> list[tuple[int, int]]:
    """Index pairs (i, j) whose time difference is the closest to delta_s, within rel_tol * delta_s.

    Consecutive mode (evo's convention for the other units): the next pair starts at the
    previous pair's end.
    """
    t_s = np.asarray(t_s, float)
    target = t_s + delta_s
    j = np.clip(np.searchsorted(t_s, target), 1, len(t_s) - 1)
    closer_below = np.abs(t_s[j - 1] - target) <= np.abs(t_s[j] - target)
    j = np.where(closer_below, j - 1, j)
    ok = (np.abs(t_s[j] - target) <= rel_tol * delta_s) & (j > np.arange(len(t_s)))
    if all_pairs:
        return [(int(i), int(j[i])) for i in np.flatnonzero(ok)]
    pairs, i = [], 0
    while i < len(t_s):
        if ok[i]:
            pairs.append((i, int(j[i])))
            i = int(j[i])
        else:
            i += 1
    return pairs


def rpe_pairs(est: PoseTrajectory3D, delta: float, unit: str, rel_tol: float = 0.1,
              all_pairs: bool = False) -> list[tuple[int, int]]:
    if unit == "seconds":
        pairs = time_pairs(est.timestamps, delta, rel_tol, all_pairs)
    else:
        evo_unit = Unit.frames if unit == "frames" else Unit.meters
        try:
            pairs = list(id_pairs_from_delta(est.poses_se3, int(delta) if unit == "frames" else delta, evo_unit,
                                             rel_tol, all_pairs))
        except FilterException:
            pairs = []
    return pairs


def rpe_metrics(est_aligned: PoseTrajectory3D, gt: PoseTrajectory3D, delta: float, unit: str,
                rel_tol: float = 0.1, all_pairs: bool = False) -> dict:
    """RPE translation (m) and rotation angle (deg) statistics over the pairs at `delta` `unit`."""
    pairs = rpe_pairs(est_aligned, delta, unit, rel_tol, all_pairs)
    trans = rot = np.zeros(0)  # no pairs (a trajectory shorter than delta): statistics are None
    if pairs:
        Q, P = gt.poses_se3, est_aligned.poses_se3
        E = np.array([RPE.rpe_base(Q[i], Q[j], P[i], P[j]) for i, j in pairs])
        trans = np.linalg.norm(E[:, :3, 3], axis=1)
        rot = np.degrees(np.linalg.norm(so3.log(E[:, :3, :3]), axis=1))  # evo's angle |Log R_E|, vectorised
    t, r = sample_statistics(trans), sample_statistics(rot)
    return {"delta": float(delta), "unit": unit, "all_pairs": bool(all_pairs), "num_pairs": len(pairs),
            "trans_rmse_m": t["rmse"], "trans_mean_m": t["mean"], "trans_median_m": t["median"],
            "trans_max_m": t["max"], "trans_std_m": t["std"],
            "rot_rmse_deg": r["rmse"], "rot_mean_deg": r["mean"], "rot_median_deg": r["median"],
            "rot_max_deg": r["max"], "rot_std_deg": r["std"]}
