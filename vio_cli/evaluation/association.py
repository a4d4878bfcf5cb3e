"""Pair estimate poses with ground-truth poses in time (evo's matching), with a clear error when
the two do not overlap (EuRoC ground truth often starts later than the sensors)."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from evo.core.sync import matching_time_indices
from evo.core.trajectory import PoseTrajectory3D

from vio_cli.io.errors import InputError


@dataclass(frozen=True, eq=False)
class Association:
    est: PoseTrajectory3D  # the matched estimate poses
    gt: PoseTrajectory3D  # ground truth at the same times (nearest sample, or interpolated)
    est_ids: np.ndarray  # indices of the matched poses in the estimate
    gt_ids: np.ndarray  # indices of the nearest ground-truth samples
    method: str
    max_diff_s: float
    num_estimate_poses: int

    @property
    def num_poses(self) -> int:
        return len(self.est_ids)

    @property
    def num_unmatched(self) -> int:
        return self.num_estimate_poses - len(self.est_ids)


def _span(t: np.ndarray) -> str:
    return f"[{t[0]:.3f}, {t[-1]:.3f}] s"


def associate(est: PoseTrajectory3D, gt: PoseTrajectory3D, method: str = "nearest", max_diff_s: float = 0.01,
              est_source: str | None = None, gt_source: str | None = None) -> Association:
    """Matched copies of `est` and `gt`.

    nearest: evo's association (sync.associate_trajectories): the shorter trajectory's stamps are
    matched to the closest stamps of the longer one within max_diff_s, so the numbers equal
    `evo_ape --t_max_diff`. interpolate: every estimate stamp with a ground-truth sample within
    max_diff_s is kept, and the ground truth is interpolated (lerp, slerp) at exactly that time.
    """
    t_e, t_g = est.timestamps, gt.timestamps
    if t_e[-1] < t_g[0] - max_diff_s or t_e[0] > t_g[-1] + max_diff_s:
        raise InputError(est_source, f"no overlap in time with the ground truth {gt_source or ''}: estimate spans "
                                     f"{_span(t_e)}, ground truth {_span(t_g)}".replace("  ", " "))
    if method == "interpolate" or est.num_poses <= gt.num_poses:
        ids_e, ids_g = matching_time_indices(t_e, t_g, max_diff_s)
    else:
        ids_g, ids_e = matching_time_indices(t_g, t_e, max_diff_s)
    ids_e, ids_g = np.asarray(ids_e, dtype=int), np.asarray(ids_g, dtype=int)
    if len(ids_e) < 2:
        raise InputError(est_source, f"only {len(ids_e)} pose(s) within {max_diff_s} s of a ground-truth pose "
                                     f"(estimate spans {_span(t_e)}, ground truth {_span(t_g)}); "
                                     f"check the time units or raise association.max_diff_s")
    est_m = copy.deepcopy(est)
    est_m.reduce_to_ids(ids_e)
    if method == "interpolate":
        gt_m = gt.interpolate(est_m.timestamps)
    else:
        gt_m = copy.deepcopy(gt)
        gt_m.reduce_to_ids(ids_g)
    return Association(est=est_m, gt=gt_m, est_ids=ids_e, gt_ids=ids_g, method=method, max_diff_s=max_diff_s,
                       num_estimate_poses=est.num_poses)
