"""The back end (Sec. IV, VI-D/E, VII): MAP estimate of all keyframe states by iSAM2 or batch LM.

`optimize(problem, config)` builds the factor graph keyframe by keyframe: a prior on the
first state, one preintegrated IMU factor and one bias random-walk factor per interval, one
structureless vision factor per feature track (added once the track has two observations
and grown as it gains more). New keyframes start from the IMU prediction (eq. 38) from the
latest estimate.

* iSAM2 (default): one update per keyframe, full smoothing, no marginalisation, plus
  `isam2.extra_iterations` further updates without new factors. Only the newest state is
  read out per step (for the next prediction), with its marginal covariance (outside the
  timed update): the real-time estimate. The full smoothed estimate and its marginals are
  computed once, at the end.
* batch: Levenberg-Marquardt on the whole graph, re-solved every `batch.reoptimize_every`
  keyframes so that predictions start near the optimum, and once more at the end. The
  real-time view of a keyframe is taken after the first solve that included it.

Numerical failures (an indeterminant linear system, NaN, a bias or speed beyond
`limits`) raise BackendError naming the keyframe and the variable.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field
from typing import Callable

import gtsam
import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.errors import BackendError, describe_gtsam_error
from vio_cli.backend.factors import (B, V, X, SmartFactorMaker, bias_random_walk_factor, bias_vectors,
                                     gtsam_imu_factor, gtsam_preintegration, gtsam_preintegration_params,
                                     imu_custom_factor, make_bias, prior_factors)
from vio_cli.backend.initialisation import InitialState
from vio_cli.imu.factor_math import predict_state
from vio_cli.imu.noise import ImuNoise
from vio_cli.imu.preintegrated import Preintegrated
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import CameraSensor, ImuSamples
from vio_cli.io.tracks import Tracks


@dataclass(frozen=True)
class BackendProblem:
    """Everything the back end needs. The keyframes are the intervals' end points of `pre`
    (contiguous: t_j[k] == t_i[k+1]); every track timestamp must be one of them. `imu` (raw
    samples) is needed only for imu_factor = "gtsam"."""

    pre: Preintegrated
    tracks: Tracks
    camera: CameraSensor
    noise: ImuNoise
    initial: InitialState
    imu: ImuSamples | None = None
    pre_path: str | None = None  # for error messages
    tracks_path: str | None = None


@dataclass(frozen=True)
class OptimizeResult:
    t_ns: np.ndarray  # (N,) keyframe times
    R: np.ndarray  # (N,3,3) R_WB
    p: np.ndarray  # (N,3)
    v: np.ndarray  # (N,3)
    bias_gyro: np.ndarray  # (N,3)
    bias_acc: np.ndarray  # (N,3)
    pose_cov: np.ndarray  # (N,6,6) marginal of the pose, tangent [rot, trans] (body frame), final
    timing_keyframe: np.ndarray  # (U,) keyframe index of each update
    timing_num_factors: np.ndarray  # (U,)
    timing_update_ms: np.ndarray  # (U,)
    # the real-time ("filtered") view: keyframe i's pose estimate and marginal right after the
    # update that added it, when it was the newest state (the paper's Fig. 8-9 "current pose")
    pose_cov_newest: np.ndarray  # (N,6,6)
    R_newest: np.ndarray  # (N,3,3)
    p_newest: np.ndarray  # (N,3)
    stats: dict = field(default_factory=dict)


def keyframe_times(pre: Preintegrated, path: str | None = None) -> np.ndarray:
    if len(pre) == 0:
        raise InputError(path, "no preintegrated intervals (need at least two keyframes)")
    if np.any(pre.t_i_ns[1:] != pre.t_j_ns[:-1]):
        k = int(np.argmax(pre.t_i_ns[1:] != pre.t_j_ns[:-1]))
        raise InputError(path, f"intervals are not contiguous: interval {k + 1} starts at {pre.t_i_ns[k + 1]}, "
                               f"interval {k} ends at {pre.t_j_ns[k]}")
    return np.concatenate([pre.t_i_ns[:1], pre.t_j_ns]).astype(np.int64)


def _observations_per_keyframe(tracks: Tracks, kf_t: np.ndarray, path: str | None):
    idx = np.searchsorted(kf_t, tracks.t_ns)
    ok = (idx < len(kf_t)) & (kf_t[np.minimum(idx, len(kf_t) - 1)] == tracks.t_ns)
    if not ok.all():
        m = int(np.argmax(~ok))
        raise InputError(path, f"observation at t = {tracks.t_ns[m]} ns is not at a keyframe of the "
                               f"preintegrated intervals (rebuild them with --keyframes from these tracks)")
    bounds = np.searchsorted(idx, np.arange(len(kf_t) + 1))  # rows are sorted by time
    return [(tracks.feature_id[bounds[i]:bounds[i + 1]], tracks.uv[bounds[i]:bounds[i + 1]])
            for i in range(len(kf_t))]


@dataclass
class _Track:
    obs: list
    factor: object = None
    slot: int | None = None
    parallax_px: float = 0.0  # largest distance of an observation from the first one


class _GraphBuilder:
    """The factors and initial values of keyframe i (shared by both solvers)."""

    def __init__(self, problem: BackendProblem, cfg: OptimizeConfig):
        self.p = problem
        self.cfg = cfg
        self.kf_t = keyframe_times(problem.pre, problem.pre_path)
        self.obs = _observations_per_keyframe(problem.tracks, self.kf_t, problem.tracks_path)
        self.maker = SmartFactorMaker(problem.camera, cfg.vision)
        self.tracks: dict[int, _Track] = {}
        if cfg.imu_factor == "gtsam":
            if problem.imu is None:
                raise InputError(None, "--imu-factor gtsam needs the raw IMU samples")
            g = np.asarray(problem.pre.gravity, float)
            if np.abs(g[:2]).max() > 1e-9 or not g[2] < 0:
                raise InputError(problem.pre_path, f"gravity {g.tolist()} is not along -z; GTSAM's ImuFactor "
                                                   f"here uses the z-up world of MakeSharedU")
            self.pim_params = gtsam_preintegration_params(problem.noise, -g[2], cfg.integration_sigma)
        self.num_smart = 0
        self.smart_factors: dict[int, object] = {}  # the vision factors in the graph, by id()

    def vision_summary(self, values: gtsam.Values) -> dict:
        """How many vision factors triangulate at `values` (the rest are zeroed: degenerate, behind
        the camera, too far, or rejected as outliers)."""
        valid = sum(bool(f.point(values).valid()) for f in self.smart_factors.values())
        return {"vision_factors_valid": valid, "vision_factors_zeroed": len(self.smart_factors) - valid}

    def imu_factor_and_prediction(self, i: int, pose: gtsam.Pose3, vel: np.ndarray, bias: gtsam.imuBias.ConstantBias):
        """IMU factor (i-1, i) and the predicted (pose_i, vel_i) from the estimate of i-1 (eq. 38)."""
        k = i - 1
        pre = self.p.pre
        if self.cfg.imu_factor == "gtsam":
            pim = gtsam_preintegration(self.p.imu, int(pre.t_i_ns[k]), int(pre.t_j_ns[k]), self.pim_params,
                                       pre.bias_gyro[k], pre.bias_acc[k])
            nav = pim.predict(gtsam.NavState(pose, vel), bias)
            return gtsam_imu_factor(pim, k, i), nav.pose(), np.asarray(nav.velocity())
        bg, ba = bias_vectors(bias)
        R_j, p_j, v_j = predict_state(pre, k, pose.rotation().matrix(), pose.translation(), vel, bg, ba)
        return imu_custom_factor(pre, k, k, i), gtsam.Pose3(gtsam.Rot3(R_j), p_j), v_j

    def keyframe(self, i: int, latest):
        """(factors list, Values, grown [(slot, key)], new smart [(feature_id, position)], replaced slots).

        `latest` = (pose, vel, bias) estimate of keyframe i-1 (None for i = 0)."""
        factors, values = [], gtsam.Values()
        if i == 0:
            s = self.p.initial
            pose, vel, bias = gtsam.Pose3(gtsam.Rot3(s.R), s.p), np.asarray(s.v, float), make_bias(s.bias_gyro, s.bias_acc)
            factors += prior_factors(pose, vel, bias, self.cfg.prior, 0)
        else:
            f, pose, vel = self.imu_factor_and_prediction(i, *latest)
            bias = latest[2]
            dt = (self.kf_t[i] - self.kf_t[i - 1]) * 1e-9
            factors += [f, bias_random_walk_factor(i - 1, i, dt, self.p.noise)]
        values.insert(X(i), pose)
        values.insert(V(i), vel)
        values.insert(B(i), bias)
        grown, new_smart, replaced = [], [], []
        affected_keys = self.cfg.vision.growth == "affected-keys"
        vis = self.cfg.vision
        for fid, uv in zip(*self.obs[i]):
            tr = self.tracks.get(int(fid))
            # local map: a factor holding an observation older than the span (its track was seen
            # again after a gap) stays in the graph as it is and the track starts afresh. Replacing
            # it would mark its oldest keyframe, up to the start of the trajectory, and make iSAM2
            # re-eliminate everything since (update time growing along the trajectory); growing a
            # track without gaps marks keyframes of the last max_track_span only.
            stale = (vis.max_track_span > 0 and tr is not None and tr.factor is not None
                     and tr.obs[0][0] < i - vis.max_track_span)
            if tr is None or (vis.max_track_gap > 0 and i - tr.obs[-1][0] > vis.max_track_gap) or stale:
                tr = self.tracks[int(fid)] = _Track([])  # a new track; the old factor stays as it is
            tr.obs.append((i, uv))
            dropped = vis.max_track_span > 0 and tr.obs[0][0] <= i - vis.max_track_span
            if dropped:  # the factor keeps the observations of the last max_track_span keyframes only
                tr.obs = [o for o in tr.obs if o[0] > i - vis.max_track_span]
            tr.parallax_px = max(tr.parallax_px, float(np.hypot(*(uv - tr.obs[0][1]))))
            if tr.factor is None and tr.parallax_px < vis.min_parallax_px:
                continue
            if tr.factor is not None and len(tr.obs) < vis.min_observations:
                replaced.append(tr.slot)  # too few observations left in the span: remove the factor
                del self.smart_factors[id(tr.factor)]
                tr.factor, tr.slot = None, None
                continue
            if tr.factor is not None and affected_keys and not dropped:
                tr.factor.add(np.asarray(uv, float), X(i))  # the factor in the graph grows in place
                grown.append((tr.slot, X(i)))
            elif len(tr.obs) >= vis.min_observations:
                if tr.factor is not None:
                    replaced.append(tr.slot)
                    del self.smart_factors[id(tr.factor)]
                else:
                    self.num_smart += 1
                tr.factor = self.maker.make(tr.obs)
                self.smart_factors[id(tr.factor)] = tr.factor
                new_smart.append((int(fid), len(factors)))
                factors.append(tr.factor)
        return factors, values, grown, new_smart, replaced


def _check_state(i: int, t_ns: int, pose: gtsam.Pose3, vel: np.ndarray, bias, cfg: OptimizeConfig):
    where = f"keyframe {i} (t = {t_ns} ns)"
    bg, ba = bias_vectors(bias)
    for name, x in (("pose", np.concatenate([pose.translation(), pose.rotation().matrix().ravel()])),
                    ("velocity", vel), ("gyro bias", bg), ("accelerometer bias", ba)):
        if not np.all(np.isfinite(x)):
            raise BackendError(f"{where}: the {name} estimate is NaN or infinite")
    lim = cfg.limits
    if np.linalg.norm(bg) > lim.max_gyro_bias:
        raise BackendError(f"{where}: the gyro bias ran away to |bg| = {np.linalg.norm(bg):.3g} rad/s "
                           f"(> limits.max_gyro_bias = {lim.max_gyro_bias})")
    if np.linalg.norm(ba) > lim.max_acc_bias:
        raise BackendError(f"{where}: the accelerometer bias ran away to |ba| = {np.linalg.norm(ba):.3g} m/s^2 "
                           f"(> limits.max_acc_bias = {lim.max_acc_bias})")
    if np.linalg.norm(vel) > lim.max_speed:
        raise BackendError(f"{where}: the velocity ran away to {np.linalg.norm(vel):.3g} m/s "
                           f"(> limits.max_speed = {lim.max_speed})")


def _latest_isam2(isam: gtsam.ISAM2, i: int):
    """The estimate of keyframe i only (not calculateEstimate() of everything: that back-substitutes
    the whole trajectory and would make each step O(N))."""
    return (isam.calculateEstimatePose3(X(i)), np.asarray(isam.calculateEstimateVector(V(i))),
            isam.calculateEstimateConstantBias(B(i)))


def _latest_values(values: gtsam.Values, i: int):
    return values.atPose3(X(i)), np.asarray(values.atVector(V(i))), values.atConstantBias(B(i))


def _states(values: gtsam.Values, n: int, kf_t):
    poses = [values.atPose3(X(i)) for i in range(n)]
    biases = [bias_vectors(values.atConstantBias(B(i))) for i in range(n)]
    return dict(t_ns=np.asarray(kf_t[:n], np.int64),
                R=np.array([q.rotation().matrix() for q in poses]),
                p=np.array([q.translation() for q in poses]),
                v=np.array([values.atVector(V(i)) for i in range(n)]),
                bias_gyro=np.array([b[0] for b in biases]), bias_acc=np.array([b[1] for b in biases]))


def _newest(poses: list, covs: list) -> dict:
    """OptimizeResult's real-time fields from the per-keyframe Pose3 estimates and 6x6 marginals."""
    return dict(pose_cov_newest=np.array(covs), R_newest=np.array([q.rotation().matrix() for q in poses]),
                p_newest=np.array([q.translation() for q in poses]))


def isam2_params(cfg: OptimizeConfig) -> gtsam.ISAM2Params:
    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(cfg.isam2.relinearize_threshold)
    params.relinearizeSkip = cfg.isam2.relinearize_skip
    params.setFactorization(cfg.isam2.factorization)
    params.setOptimizationParams(gtsam.ISAM2GaussNewtonParams(cfg.isam2.wildfire_threshold))
    params.enablePartialRelinearizationCheck = cfg.isam2.partial_relinearization_check
    # a smart factor grown in place changes without iSAM2 relinearising it unless its cached
    # linear factor is dropped (ISAM2 reuses linearFactors_ for keys it does not relinearise)
    params.cacheLinearizedFactors = cfg.vision.growth != "affected-keys"
    params.findUnusedFactorSlots = cfg.vision.growth == "replace"
    return params


def local_map_ordering(i: int, span: int) -> gtsam.KeyGroupMap:
    """ISAM2UpdateParams.constrainedKeys for keyframe i with a local map (vision.max_track_span =
    span > 0): the re-eliminated variables in coarse time order, those older than the span first
    (group 0, the default of unlisted keys), then the older half of the span, the newer half, the
    new state last. iSAM2's own constraint (only the keys of new and removed factors last, the
    rest free for CCOLAMD) lets a recent variable that is re-eliminated but not observed sink below
    older ones, and the next update observing it re-eliminates those too. Measured on the paper
    scenario (seeds 0, 1): a median of 100-104 variables re-eliminated per update in laps 4-6
    instead of 86-87, and the update time of the last 50 keyframes 3x that of keyframes 50-100
    instead of 1.4-1.5x. iSAM2 drops the keys it does not re-eliminate from these groups."""
    groups = gtsam.KeyGroupMap()
    for k in range(max(0, i - span), i + 1):
        group = 3 if k == i else 2 if 2 * (i - k) < span else 1
        for key in (X(k), V(k), B(k)):
            groups.insert2(key, group)
    return groups


ProgressFn = Callable[[int, int], None]


def optimize(problem: BackendProblem, cfg: OptimizeConfig, progress: ProgressFn | None = None) -> OptimizeResult:
    """Run the back end on `problem`; `progress(i, n)` is called after each keyframe."""
    builder = _GraphBuilder(problem, cfg)
    n = len(builder.kf_t)
    from vio_cli.backend.fixed_lag import _run_fixed_lag  # here: fixed_lag imports this module
    run = {"isam2": _run_isam2, "batch": _run_batch, "fixed-lag": _run_fixed_lag}[cfg.solver]
    # Python's cyclic garbage collector scans every live object; the graph holds thousands of
    # Python callbacks, so periodic full collections would make update times grow with the
    # trajectory. Nothing here creates reference cycles, so pause it for the run.
    gc_enabled = gc.isenabled()
    gc.disable()
    try:
        return run(builder, cfg, n, progress)
    finally:
        if gc_enabled:
            gc.enable()


def _run_isam2(builder: _GraphBuilder, cfg: OptimizeConfig, n: int, progress) -> OptimizeResult:
    isam = gtsam.ISAM2(isam2_params(cfg))
    kf_t = builder.kf_t
    t_kf, t_nf, t_ms = [], [], []
    reelim, relin, estimate_ms = [], [], []  # variables re-eliminated / relinearised per update (the cost drivers)
    newest_cov, newest_pose, covariance_ms = [], [], []
    num_factors = 0
    latest = None
    span = cfg.vision.max_track_span
    for i in range(n):
        factors, values, grown, new_smart, replaced = builder.keyframe(i, latest)
        graph = gtsam.NonlinearFactorGraph()
        for f in factors:
            graph.push_back(f)
        up = gtsam.ISAM2UpdateParams()
        if grown:
            affected: dict[int, set] = {}
            for slot, key in grown:
                affected.setdefault(slot, set()).add(key)
            up.newAffectedKeys = affected
        if replaced:
            up.removeFactorIndices = replaced
        if span > 0 and i > 0:
            up.constrainedKeys = local_map_ordering(i, span)
        where = f"keyframe {i} (t = {kf_t[i]} ns)"
        t0 = time.perf_counter()
        try:
            res = isam.update(graph, values, up)
            for _ in range(cfg.isam2.extra_iterations):
                isam.update()
            t1 = time.perf_counter()
            latest = _latest_isam2(isam, i)
        except RuntimeError as exc:
            raise BackendError(f"{where}: {describe_gtsam_error(exc, kf_t)}") from None
        t_ms.append((time.perf_counter() - t0) * 1e3)
        estimate_ms.append((time.perf_counter() - t1) * 1e3)
        t2 = time.perf_counter()
        try:  # outside the timed update: the marginal of the newest state is the real-time covariance
            newest_cov.append(isam.marginalCovariance(X(i)))
        except RuntimeError as exc:
            raise BackendError(f"{where}: marginal covariance: {describe_gtsam_error(exc, kf_t)}") from None
        newest_pose.append(latest[0])
        covariance_ms.append((time.perf_counter() - t2) * 1e3)
        reelim.append(res.getVariablesReeliminated())
        relin.append(res.getVariablesRelinearized())
        slots = res.getNewFactorsIndices()
        for fid, pos in new_smart:
            builder.tracks[fid].slot = int(slots[pos])
        num_factors += len(factors) - len(replaced)
        t_kf.append(i)
        t_nf.append(num_factors)
        _check_state(i, int(kf_t[i]), *latest, cfg)
        if progress is not None:
            progress(i + 1, n)
    try:
        est = isam.calculateEstimate()
        cov = np.array([isam.marginalCovariance(X(i)) for i in range(n)])
    except RuntimeError as exc:
        raise BackendError(f"final marginals: {describe_gtsam_error(exc, kf_t)}") from None
    return OptimizeResult(**_states(est, n, kf_t), pose_cov=cov, timing_keyframe=np.array(t_kf),
                          timing_num_factors=np.array(t_nf), timing_update_ms=np.array(t_ms),
                          stats=dict(smart_factors=builder.num_smart, keyframes=n, **builder.vision_summary(est),
                                     variables_reeliminated=np.array(reelim), variables_relinearized=np.array(relin),
                                     estimate_ms=np.array(estimate_ms), covariance_ms=np.array(covariance_ms)),
                          **_newest(newest_pose, newest_cov))


def _lm(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, cfg: OptimizeConfig) -> gtsam.Values:
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(cfg.batch.max_iterations)
    params.setRelativeErrorTol(cfg.batch.relative_error_tol)
    return gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()


def _run_batch(builder: _GraphBuilder, cfg: OptimizeConfig, n: int, progress) -> OptimizeResult:
    kf_t = builder.kf_t
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    t_kf, t_nf, t_ms = [], [], []
    newest_cov, newest_pose = [], []
    latest = None
    for i in range(n):
        factors, new_values, _, new_smart, replaced = builder.keyframe(i, latest)
        for slot in replaced:  # vision.growth = replace: drop the old copy of a grown factor
            graph.remove(slot)
        first_slot = graph.size()
        for f in factors:
            graph.push_back(f)
        for fid, pos in new_smart:
            builder.tracks[fid].slot = first_slot + pos
        values.insert(new_values)
        if i % cfg.batch.reoptimize_every == 0 or i == n - 1:
            t0 = time.perf_counter()
            try:
                values = _lm(graph, values, cfg)
            except RuntimeError as exc:
                raise BackendError(f"keyframe {i} (t = {kf_t[i]} ns): {describe_gtsam_error(exc, kf_t)}") from None
            t_ms.append((time.perf_counter() - t0) * 1e3)
            t_kf.append(i)
            t_nf.append(graph.nrFactors())
            # the real-time view of the keyframes added since the previous solve
            try:
                marginals = gtsam.Marginals(graph, values)
                for k in range(len(newest_pose), i + 1):
                    newest_cov.append(marginals.marginalCovariance(X(k)))
                    newest_pose.append(values.atPose3(X(k)))
            except RuntimeError as exc:
                raise BackendError(f"keyframe {i} (t = {kf_t[i]} ns): marginal covariance: "
                                   f"{describe_gtsam_error(exc, kf_t)}") from None
        latest = _latest_values(values, i)
        _check_state(i, int(kf_t[i]), *latest, cfg)
        if progress is not None:
            progress(i + 1, n)
    try:
        marginals = gtsam.Marginals(graph, values)
        cov = np.array([marginals.marginalCovariance(X(i)) for i in range(n)])
    except RuntimeError as exc:
        raise BackendError(f"final marginals: {describe_gtsam_error(exc, kf_t)}") from None
    return OptimizeResult(**_states(values, n, kf_t), pose_cov=cov, timing_keyframe=np.array(t_kf),
                          timing_num_factors=np.array(t_nf), timing_update_ms=np.array(t_ms),
                          stats=dict(smart_factors=builder.num_smart, keyframes=n,
                                     **builder.vision_summary(values)),
                          **_newest(newest_pose, newest_cov))
