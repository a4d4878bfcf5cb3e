"""The health check: a consistency test of each update's new factors at the estimate after it.

An incremental smoother takes one Gauss-Newton step per keyframe from linearisation points that the
relinearisation thresholds keep fixed, so a bad step (a wrong no-motion factor, vision factors entering
with little parallax at take-off, a linearisation point frozen far from the estimate) is not undone
by the next one: the newest states run away, the vision factors then fail to triangulate or are
rejected as outliers (their reprojection errors exceed the outlier threshold), and what remains is
IMU dead reckoning that is consistent with itself. Each update is therefore tested on what it added:

* the newest IMU factor's chi-square (9 dof; eq. 45 whitened by the preintegrated covariance, eq. 63)
  at the new estimate: a consistent one exceeds MAX_IMU_CHI2 (100) with probability < 1e-16;
* at a moving keyframe (no no-motion factors) with at least MIN_VISION_FACTORS vision factors among its
  observations: the fraction whose triangulation the estimate contradicts (rejected as an outlier, or
  behind a camera; a degenerate or far one only lacks parallax, as at a still start) and the median
  reprojection error of those that triangulate, in pixel sigmas (about 0.85 for consistent 2-4-view
  tracks: sqrt((2m - 3) / 2m)).

A failed test makes the driver repair (backend.optimize): drop the offending no-motion factors, then
relinearise the whole graph. The final estimate is tested once more (`final_inconsistency`: runs of IMU
factors, all the vision factors); where it fails it is repaired the same way over the whole run and tested
again (backend.optimize._final_test), and `vio optimize` exits 3 when it is still inconsistent, unless only
its IMU factors are and the re-solve did not move it (the optimum of its factors: a warning).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gtsam
import numpy as np

from vio_cli.backend.factors import B, V, X

# the test's limits: the newest IMU factor's chi-square (9 dof) at the new estimate (> 100: p < 1e-16 when
# consistent); of a moving keyframe's vision factors, the fraction whose point the estimate puts behind a
# camera or beyond the outlier threshold, and the median reprojection error (pixel sigmas; about 0.85
# when consistent) of those that triangulate
MAX_IMU_CHI2 = 100.0
MAX_VISION_REJECTED_FRACTION = 0.3
MAX_VISION_REPROJECTION = 2.0
# fewer vision factors than this at a keyframe say nothing about their fraction (the start, a blank wall);
# more than MAX_VISION_FACTORS are sampled down to that many (evenly; each costs a triangulation)
MIN_VISION_FACTORS = 20
MAX_VISION_FACTORS = 15
# the final test averages the IMU factors' chi-square over this many consecutive ones, against this limit
FINAL_WINDOW = 5
MAX_FINAL_IMU_CHI2 = MAX_IMU_CHI2
# a no-motion factor whose chi-square exceeds this is dropped by a repair (3 dof velocity prior, 6 dof
# between factor; p < 1e-6 for a consistent one)
MAX_NO_MOTION_CHI2 = 35.0


@dataclass(frozen=True)
class UpdateHealth:
    """The consistency test of the update that added keyframe `keyframe`."""

    keyframe: int
    imu_chi2: float  # of the IMU factor (keyframe - 1, keyframe); 0 at the first keyframe
    vision_factors: int  # vision factors in the graph among the keyframe's observations
    vision_rejected_fraction: float  # of those, outliers or behind a camera (0 when not tested)
    vision_reprojection: float  # median reprojection error of the valid ones, in sigmas (0 when not tested)
    failed: tuple[str, ...] = ()  # the tests that failed, one line each

    @property
    def ok(self) -> bool:
        return not self.failed


@dataclass
class HealthEvent:
    """A failed test, what the back end did about it, and whether the test then passed (run.yaml)."""

    keyframe: int
    t_ns: int
    failed: tuple[str, ...]
    actions: list = field(default_factory=list)
    recovered: bool = False
    repair_ms: float = 0.0

    def as_dict(self) -> dict:
        return {"keyframe": self.keyframe, "t_ns": self.t_ns, "failed": list(self.failed),
                "actions": list(self.actions), "recovered": self.recovered}

    def describe(self) -> str:
        return (f"keyframe {self.keyframe}: {self.failed[0]}; " + ", ".join(self.actions)
                + ("" if self.recovered else " (did not pass)"))


def factor_values(solver, keyframes, poses=()) -> gtsam.Values:
    """The solver's current estimate of every variable of `keyframes`, and of the pose alone of `poses`."""
    values = gtsam.Values()
    keyframes = set(keyframes)
    for k in sorted(keyframes):
        s = solver.estimate(k)
        values.insert(X(k), s.pose)
        values.insert(V(k), s.velocity)
        values.insert(B(k), s.bias)
    for k in sorted(set(poses) - keyframes):
        values.insert(X(k), solver.pose(k))
    return values


def tested_vision_factors(tracks: list) -> list:
    """Those of the tracks (with a vision factor) whose factors the test triangulates: all of them, or
    MAX_VISION_FACTORS spread evenly."""
    if len(tracks) <= MAX_VISION_FACTORS:
        return tracks
    return [tracks[k] for k in np.linspace(0, len(tracks) - 1, MAX_VISION_FACTORS).round().astype(int)]


def chi2(factor, values: gtsam.Values) -> float:
    """The factor's whitened squared error (GTSAM's error() is half of it)."""
    return 2.0 * float(factor.error(values))


def check_update(i: int, imu_factor, vision_factors: list, still: bool,
                 values: gtsam.Values) -> UpdateHealth:
    """The test of the update that added keyframe i: `imu_factor` (None at i = 0), the vision factors to
    test (tested_vision_factors of those in the graph among keyframe i's observations), whether i got
    no-motion factors, and the estimate of every variable they involve."""
    imu = chi2(imu_factor, values) if imu_factor is not None else 0.0
    failed = []
    if not np.isfinite(imu) or imu > MAX_IMU_CHI2:
        failed.append(f"IMU factor chi2 {imu:.3g} over 9 dof (> {MAX_IMU_CHI2:g})")
    fraction, reprojection = 0.0, 0.0
    if not still and len(vision_factors) >= MIN_VISION_FACTORS:
        errors, rejected = [], 0
        for f in vision_factors:
            point = f.point(values)
            if point.valid():
                errors.append(np.sqrt(chi2(f, values) / (2 * len(f.keys()))))
            elif point.outlier() or point.behindCamera():
                rejected += 1
        fraction = rejected / len(vision_factors)
        reprojection = float(np.median(errors)) if errors else 0.0
        if fraction > MAX_VISION_REJECTED_FRACTION:
            failed.append(f"the estimate puts {rejected} of {len(vision_factors)} vision factors' points behind a "
                          f"camera or beyond the outlier threshold (fraction {fraction:.2f} > "
                          f"{MAX_VISION_REJECTED_FRACTION:g})")
        elif reprojection > MAX_VISION_REPROJECTION:
            failed.append(f"median reprojection error {reprojection:.2f} sigma (> {MAX_VISION_REPROJECTION:g})")
    return UpdateHealth(i, imu, len(vision_factors), fraction, reprojection, tuple(failed))


def imu_inconsistency(imu_factors: list, values: gtsam.Values, kf_t: np.ndarray) -> str | None:
    """Why the IMU factors contradict the final estimate `values`, or None: the mean chi-square of
    FINAL_WINDOW consecutive IMU factors (`imu_factors[j - 1]` joins keyframes j - 1 and j) above
    MAX_FINAL_IMU_CHI2 (a single factor may exceed it where the platform vibrates beyond the IMU's noise model,
    e.g. while the motors spin up on the ground; a wrong estimate contradicts a run of them)."""
    c = np.array([chi2(f, values) for f in imu_factors])
    if not len(c):
        return None
    width = min(FINAL_WINDOW, len(c))
    c = np.where(np.isfinite(c), c, np.inf)
    mean = np.convolve(c, np.ones(width) / width, mode="valid")
    bad = np.flatnonzero(~(mean <= MAX_FINAL_IMU_CHI2))
    if not len(bad):
        return None
    j = int(bad[0]) + 1
    return (f"at keyframes {j}-{j + width - 1} (t = {kf_t[j]} ns on) the mean chi2 of {width} IMU factors is "
            f"{mean[bad[0]]:.3g} over 9 dof (> {MAX_FINAL_IMU_CHI2:g}; the run's median {np.median(c):.3g})")


def vision_inconsistency(vision_factors: list, values: gtsam.Values, kf_t: np.ndarray) -> str | None:
    """Why the vision factors contradict the final estimate `values`, or None: more than
    MAX_VISION_REJECTED_FRACTION of them with their point behind a camera or beyond the outlier
    threshold."""
    rejected = [f for f in vision_factors if (p := f.point(values)).outlier() or p.behindCamera()]
    if not vision_factors or len(rejected) <= MAX_VISION_REJECTED_FRACTION * len(vision_factors):
        return None
    last = [max(int(gtsam.Symbol(key).index()) for key in f.keys()) for f in rejected]
    k = int(np.median(last))
    return (f"it puts {len(rejected)} of {len(vision_factors)} vision factors' points behind a camera or beyond "
            f"the outlier threshold (> {MAX_VISION_REJECTED_FRACTION:g}), most around keyframe {k} "
            f"(t = {kf_t[k]} ns)")


def final_inconsistency(imu_factors: list, vision_factors: list, values: gtsam.Values,
                        kf_t: np.ndarray) -> str | None:
    """Why the final estimate `values` is inconsistent, or None: its IMU factors' (imu_inconsistency),
    else its vision factors' (vision_inconsistency)."""
    return imu_inconsistency(imu_factors, values, kf_t) or vision_inconsistency(vision_factors, values, kf_t)
