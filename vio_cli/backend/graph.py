"""The factor graph of Sec. IV, built keyframe by keyframe for any solver.

Per keyframe i: the variables X(i) (Pose3), V(i) (world velocity), B(i) (imuBias.ConstantBias),
starting from the IMU prediction (eq. 38) from the estimate of keyframe i-1; a prior on the first
state; one preintegrated IMU factor (eq. 45) and one bias random-walk factor (eq. 46-48) per
interval; one structureless vision factor per feature track (Sec. VII), added once the track has
enough observations (and parallax and baseline) and grown as it gains more; and, at keyframes where
the platform stands still, zero-velocity and no-motion factors (config no_motion). For the final
estimate, a feature seen again after a gap gets one factor of all its observations (rejoin_returning:
vision.rejoin_at_end, the loops the online local map leaves open).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import gtsam
import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.factors import (
    GTSAM_INTEGRATION_SIGMA,
    B,
    SmartFactorMaker,
    V,
    X,
    bias_random_walk_factor,
    bias_vectors,
    gtsam_imu_factor,
    gtsam_preintegration,
    gtsam_preintegration_params,
    imu_custom_factor,
    make_bias,
    no_motion_factors,
    prior_factors,
)
from vio_cli.backend.problem import BackendProblem, keyframe_times, observations_per_keyframe
from vio_cli.data import Preintegrated
from vio_cli.data.tracks import track_starts
from vio_cli.geometry import so3
from vio_cli.imu.factor_math import correct_for_bias, predict_state
from vio_cli.io.errors import InputError

# a vision factor needs two views of its track (the least that triangulates); a track left with fewer in
# its span loses its factor
MIN_TRACK_OBSERVATIONS = 2
# keyframe i is still (no-motion factors) when the features it shares with keyframe i-1 (at least
# NO_MOTION_MIN_FEATURES of them, to tell) moved a median of at most NO_MOTION_MAX_MEDIAN_PX: noise alone
# moves a feature by a median of 1.67 sigma_px (two Gaussian pixels), motion by tens of px per keyframe;
# and the interval's preintegrated rotation (at the estimated gyro bias) is at most NO_MOTION_MAX_ROTATION_RAD
# (the speed test is the key no_motion.max_speed)
NO_MOTION_MIN_FEATURES = 10
NO_MOTION_MAX_MEDIAN_PX = 2.5
NO_MOTION_MAX_ROTATION_RAD = 0.005


@dataclass
class Track:
    """A feature's observations [(keyframe, uv)] and its vision factor in the graph (if any)."""

    obs: list
    factor: object = None
    slot: int | None = None  # the factor's index in the solver's graph
    parallax_px: float = 0.0  # largest distance of an observation from the first one
    uv_first: tuple | None = None  # the first observation's uv, as Python floats


@dataclass
class KeyframeFactors:
    """What keyframe i adds to the graph, for a solver."""

    index: int
    factors: list  # new factors, in this order
    values: gtsam.Values  # initial values of X(i), V(i), B(i)
    grown: list = field(default_factory=list)  # (slot, key): vision factors grown in place by X(i)
    new_vision: list = field(default_factory=list)  # (Track, position in `factors`): new vision factors
    removed_slots: list = field(default_factory=list)  # vision factors to remove from the graph
    observed: list = field(default_factory=list)  # (feature id, Track) observed at this keyframe
    imu_factor: object = None  # the IMU factor (index - 1, index), also in `factors` (None at index 0)
    no_motion: list = field(default_factory=list)  # positions in `factors` of the no-motion factors (still)


@dataclass(frozen=True)
class KeyframeState:
    """An estimate of one keyframe's variables."""

    pose: gtsam.Pose3
    velocity: np.ndarray
    bias: gtsam.imuBias.ConstantBias

    @classmethod
    def from_values(cls, values: gtsam.Values, i: int) -> "KeyframeState":
        """Keyframe i's variables X(i), V(i), B(i) in `values`."""
        return cls(values.atPose3(X(i)), np.asarray(values.atVector(V(i))), values.atConstantBias(B(i)))


class GraphBuilder:
    """The factors and initial values of each keyframe, and the feature tracks behind the vision factors."""

    def __init__(self, problem: BackendProblem, cfg: OptimizeConfig):
        self.problem = problem
        self.cfg = cfg
        self.pre = problem.pre  # grows with extend()
        self.keyframe_times = keyframe_times(problem.pre, problem.pre_path)
        self.observations = observations_per_keyframe(problem.tracks, self.keyframe_times, problem.tracks_path)
        self.maker = SmartFactorMaker(problem.camera, cfg.vision)
        self.tracks: dict[int, Track] = {}
        if cfg.imu_factor == "gtsam":
            if problem.imu is None:
                raise InputError(None, "--imu-factor gtsam needs the raw IMU samples")
            g = np.asarray(problem.pre.gravity, float)
            if np.abs(g[:2]).max() > 1e-9 or not g[2] < 0:
                raise InputError(problem.pre_path, f"gravity {g.tolist()} is not along -z; GTSAM's ImuFactor "
                                                   f"here uses the z-up world of MakeSharedU")
            self.pim_params = gtsam_preintegration_params(problem.noise, -g[2], GTSAM_INTEGRATION_SIGMA)
        self.num_vision_factors = 0  # vision factors created (a grown copy counts once)
        self.vision_factors: dict[int, object] = {}  # the vision factors in the graph now, by id()
        self.vision_observations: dict[int, list] = {}  # ... and the observations each holds (to remake it)
        self.vision_feature: dict[int, int] = {}  # ... and the feature id whose track it is
        self.rejoined: set[int] = set()  # features given one factor of all their observations (rejoin_returning)
        self.num_refused = 0  # ... and those whose factor did not triangulate at its last test
        T_BC = np.asarray(problem.camera.T_BS, float)
        self._t_BC = T_BC[:3, 3]
        self.camera_centres: list[np.ndarray] = []  # per keyframe, at its initial estimate (baseline gate)
        self.num_still_keyframes = 0  # keyframes given no-motion factors
        # vision.max_track_span; a fixed-lag window re-links no factor to a marginalised keyframe, so none there
        self.track_span = 0 if cfg.solver == "fixed-lag" else cfg.vision.max_track_span
        self.no_motion: dict[int, list] = {}  # keyframe -> [(factor, slot)] of its no-motion factors in the graph

    def extend(self, pre: Preintegrated, feature_id: np.ndarray, uv: np.ndarray) -> None:
        """One more keyframe, at the end of `pre` (the intervals so far, the last one new), observed at
        `feature_id`, `uv` (its rows of tracks.csv): for a back end that takes keyframes as a front end
        makes them (vio_cli.pipeline.stream)."""
        self.pre = pre
        self.keyframe_times = keyframe_times(pre)
        self.observations.append((feature_id, uv))

    @property
    def num_keyframes(self) -> int:
        return len(self.keyframe_times)

    def vision_summary(self, values: gtsam.Values) -> dict:
        """How many vision factors triangulate at `values` (the rest are zeroed: degenerate, behind
        the camera, too far, or rejected as outliers)."""
        valid = sum(bool(f.point(values).valid()) for f in self.vision_factors.values())
        return {"vision_factors_valid": valid, "vision_factors_zeroed": len(self.vision_factors) - valid}

    def _imu_factor_and_prediction(self, i: int, latest: KeyframeState):
        """IMU factor (i-1, i) and the predicted (pose_i, vel_i) from the estimate of i-1 (eq. 38)."""
        k = i - 1
        pre = self.pre
        if self.cfg.imu_factor == "gtsam":
            pim = gtsam_preintegration(self.problem.imu, int(pre.t_i_ns[k]), int(pre.t_j_ns[k]), self.pim_params,
                                       pre.bias_gyro[k], pre.bias_acc[k])
            nav = pim.predict(gtsam.NavState(latest.pose, latest.velocity), latest.bias)
            return gtsam_imu_factor(pim, k, i), nav.pose(), np.asarray(nav.velocity())
        bg, ba = bias_vectors(latest.bias)
        R_j, p_j, v_j = predict_state(pre, k, latest.pose.rotation().matrix(), latest.pose.translation(),
                                      latest.velocity, bg, ba)
        return imu_custom_factor(pre, k, k, i), gtsam.Pose3(gtsam.Rot3(R_j), p_j), v_j

    def is_still(self, i: int, latest: KeyframeState, predicted_velocity: np.ndarray) -> bool:
        """Whether the platform stood still between keyframes i-1 and i (config no_motion): the
        features seen at both moved a median of at most NO_MOTION_MAX_MEDIAN_PX, the interval's rotation is
        at most NO_MOTION_MAX_ROTATION_RAD, and the speed estimated at i-1 (`latest`) and predicted at i by the IMU
        are at most max_speed (image motion alone cannot tell a still platform from a slow one far
        from what it sees; the IMU alone cannot tell it from constant velocity). The rotation is the
        preintegrated one corrected (eq. 44) to the gyro bias estimated at i-1: the intervals are
        preintegrated at a bias that is usually zero, and a real gyro's bias (EuRoC's ADIS16448:
        0.08 rad/s) turns 0.016 rad in 0.2 s, three times NO_MOTION_MAX_ROTATION_RAD, so that a still start would
        never be seen as still."""
        nm = self.cfg.no_motion
        if not nm.enabled or i == 0:
            return False
        if max(np.linalg.norm(latest.velocity), np.linalg.norm(predicted_velocity)) > nm.max_speed:
            return False
        bias_gyro, bias_acc = bias_vectors(latest.bias)
        dR, _, _ = correct_for_bias(self.pre, i - 1, bias_gyro, bias_acc)
        if np.linalg.norm(so3.log(dR)) > NO_MOTION_MAX_ROTATION_RAD:
            return False
        (ids_a, uv_a), (ids_b, uv_b) = self.observations[i - 1], self.observations[i]
        _, a, b = np.intersect1d(ids_a, ids_b, assume_unique=True, return_indices=True)
        if len(a) < NO_MOTION_MIN_FEATURES:
            return False
        return float(np.median(np.linalg.norm(uv_b[b] - uv_a[a], axis=1))) <= NO_MOTION_MAX_MEDIAN_PX

    def keyframe(self, i: int, latest: KeyframeState | None) -> KeyframeFactors:
        """The factors and values keyframe i adds; `latest` is the estimate of keyframe i-1 (None for i = 0)."""
        factors, imu_factor, no_motion = [], None, []
        if i == 0:
            s = self.problem.initial
            pose, vel = gtsam.Pose3(gtsam.Rot3(s.R), s.p), np.asarray(s.v, float)
            bias = make_bias(s.bias_gyro, s.bias_acc)
            factors += prior_factors(pose, vel, bias, self.cfg.prior, 0, s.pose_covariance, s.velocity_covariance,
                                     s.bias_sigmas)
        else:
            imu_factor, pose, vel = self._imu_factor_and_prediction(i, latest)
            bias = latest.bias
            dt = (self.keyframe_times[i] - self.keyframe_times[i - 1]) * 1e-9
            factors += [imu_factor, bias_random_walk_factor(i - 1, i, dt, self.problem.noise)]
            if self.is_still(i, latest, vel):
                self.num_still_keyframes += 1
                no_motion = list(range(len(factors), len(factors) + 2))
                factors += no_motion_factors(i - 1, i)
                pose, vel = latest.pose, np.zeros(3)
        self.camera_centres.append(np.asarray(pose.translation()) + pose.rotation().matrix() @ self._t_BC)
        values = gtsam.Values()
        values.insert(X(i), pose)
        values.insert(V(i), vel)
        values.insert(B(i), bias)
        update = KeyframeFactors(i, factors, values, imu_factor=imu_factor, no_motion=no_motion)
        affected_keys = self.cfg.vision.growth == "affected-keys"
        vis = self.cfg.vision
        centre_i = self.camera_centres[i]
        baseline_from: dict[int, float] = {}  # camera-centre distance from keyframe k to i (one per k)
        ids_i, uv_i = self.observations[i]
        # per observation: plain Python numbers (a numpy call on a 2-vector costs microseconds, and a
        # keyframe of a real front end holds 150 observations)
        for fid, uv, (u, v) in zip(ids_i.tolist(), uv_i, uv_i.tolist()):
            tr = self.tracks.get(fid)
            # local map: a factor holding an observation older than the span (its track was seen
            # again after a gap) stays in the graph as it is and the track starts afresh. Replacing
            # it would mark its oldest keyframe, up to the start of the trajectory, and make iSAM2
            # re-eliminate everything since (update time growing along the trajectory); growing a
            # track without gaps marks keyframes of the last max_track_span only.
            span = self.track_span
            stale = span > 0 and tr is not None and tr.factor is not None and tr.obs[0][0] < i - span
            if tr is None or (vis.max_track_gap > 0 and i - tr.obs[-1][0] > vis.max_track_gap) or stale:
                tr = self.tracks[fid] = Track([])  # a new track; the old factor stays as it is
            update.observed.append((fid, tr))
            tr.obs.append((i, uv))
            tr.uv_first = tr.uv_first or (u, v)
            dropped = span > 0 and tr.obs[0][0] <= i - span
            if dropped:  # the factor keeps the observations of the last max_track_span keyframes only
                tr.obs = [o for o in tr.obs if o[0] > i - span]
                tr.uv_first = tuple(tr.obs[0][1].tolist())
            tr.parallax_px = max(tr.parallax_px, float(np.hypot(u - tr.uv_first[0], v - tr.uv_first[1])))
            if tr.factor is None:
                if tr.parallax_px < vis.min_parallax_px:
                    continue
                k = tr.obs[0][0]
                if k not in baseline_from:
                    baseline_from[k] = float(np.linalg.norm(centre_i - self.camera_centres[k]))
                if baseline_from[k] < vis.min_baseline_m:
                    continue
            if tr.factor is not None and len(tr.obs) < MIN_TRACK_OBSERVATIONS:
                update.removed_slots.append(tr.slot)  # too few observations left in the span: remove the factor
                self._forget(tr.factor)
                tr.factor, tr.slot = None, None
                continue
            if tr.factor is not None and affected_keys and not dropped:
                tr.factor.add(np.asarray(uv, float), X(i))  # the factor in the graph grows in place
                self.vision_observations[id(tr.factor)].append((i, uv))
                update.grown.append((tr.slot, X(i)))
            elif len(tr.obs) >= MIN_TRACK_OBSERVATIONS:
                if tr.factor is not None:
                    update.removed_slots.append(tr.slot)
                    self._forget(tr.factor)
                else:
                    self.num_vision_factors += 1
                tr.factor = self.maker.make(tr.obs)
                self._remember(tr.factor, fid, list(tr.obs))
                update.new_vision.append((tr, len(factors)))
                factors.append(tr.factor)
        return update

    def _remember(self, factor, feature_id: int, observations: list) -> None:
        """A vision factor of feature `feature_id` over `observations` enters the graph."""
        self.vision_factors[id(factor)] = factor
        self.vision_observations[id(factor)] = observations
        self.vision_feature[id(factor)] = feature_id

    def _forget(self, factor) -> None:
        """A vision factor leaves the graph."""
        del self.vision_factors[id(factor)]
        del self.vision_observations[id(factor)]
        del self.vision_feature[id(factor)]

    def returning_features(self) -> dict[int, list]:
        """The features seen again under their id more than vision.max_track_gap keyframes after they were
        last seen (each seeing started a new track: a re-identified landmark, a loop), with all their
        observations [(keyframe, uv)] in keyframe order; none where max_track_gap is 0 (nothing is split)."""
        gap, n = self.cfg.vision.max_track_gap, len(self.camera_centres)
        if gap == 0 or n < 2:
            return {}
        ids = np.concatenate([self.observations[k][0] for k in range(n)])
        kf = np.concatenate([np.full(len(self.observations[k][0]), k) for k in range(n)])
        order, starts = track_starts(ids, kf, gap)
        f_sorted = ids[order]
        returning = np.unique(f_sorted[1:][starts[1:] & (f_sorted[1:] == f_sorted[:-1])])  # a later track's start
        if len(returning) == 0:
            return {}
        out: dict[int, list] = {}
        for k in range(n):
            feature_ids, uv = self.observations[k]
            for row in np.flatnonzero(np.isin(feature_ids, returning)):
                out.setdefault(int(feature_ids[row]), []).append((k, uv[row]))
        return out

    def rejoin_returning(self, values: gtsam.Values) -> tuple[list, list]:
        """For the final estimate (vision.rejoin_at_end): each returning feature (returning_features) gets one
        vision factor of all its observations in place of its tracks' factors, where that factor triangulates
        at `values` (the estimate so far; a point that is degenerate or an outlier beyond
        dynamic_outlier_rejection_threshold in a view: drift larger than the threshold, or an id a front end
        gave two landmarks, keeps its online factors). The online graph splits a track at a gap so that an
        update re-eliminates a bounded stretch of keyframes (max_track_gap); one solve over the whole
        graph can afford the loop. A feature already rejoined is left as it is. Returns (factors leaving the
        graph, factors entering it)."""
        returning = {fid: obs for fid, obs in self.returning_features().items() if fid not in self.rejoined}
        online: dict[int, list] = {}
        for key, factor in self.vision_factors.items():
            fid = self.vision_feature[key]
            if fid in returning:
                online.setdefault(fid, []).append(factor)
        removed, added = [], []
        for fid, obs in returning.items():
            joined = self.maker.make(obs)
            if not joined.point(values).valid():
                continue
            removed += online.get(fid, [])
            added.append((fid, obs, joined))
        for factor in removed:
            self._forget(factor)
        for fid, obs, factor in added:
            self._remember(factor, fid, obs)
            self.rejoined.add(fid)
        self.num_refused = len(returning) - len(added)
        return removed, [factor for _, _, factor in added]

    def remake_vision_factors(self, linearization_mode: str) -> dict[int, object]:
        """Every vision factor in the graph made again in `linearization_mode`, as are those made from now
        on (a solver that changes its factorization: QR cannot eliminate HESSIAN's Schur complements).
        Returns old factor's id() -> its copy, for the solver to put in its place."""
        self.cfg = replace(self.cfg, vision=replace(self.cfg.vision, linearization_mode=linearization_mode))
        self.maker = SmartFactorMaker(self.problem.camera, self.cfg.vision)
        copies = {key: self.maker.make(obs) for key, obs in self.vision_observations.items()}
        for tr in self.tracks.values():
            if tr.factor is not None:
                tr.factor = copies[id(tr.factor)]
        self.vision_factors = {id(copies[key]): copies[key] for key in self.vision_factors}
        self.vision_observations = {id(copies[key]): obs for key, obs in self.vision_observations.items()}
        self.vision_feature = {id(copies[key]): fid for key, fid in self.vision_feature.items()}
        return copies

    def assign_slots(self, update: KeyframeFactors, slots) -> None:
        """Record where the solver put the new vision and no-motion factors (slots[position in update.factors])."""
        for tr, pos in update.new_vision:
            tr.slot = int(slots[pos])
        if update.no_motion:
            self.no_motion[update.index] = [(update.factors[pos], int(slots[pos])) for pos in update.no_motion]

    def remap_slots(self, mapping: dict[int, int]) -> None:
        """A solver rebuilt its graph and renumbered the factors (old slot -> new slot; a slot without one
        held a factor that left the graph, e.g. the old copy of one this keyframe grows)."""
        for tr in self.tracks.values():
            if tr.slot is not None:
                tr.slot = mapping.get(tr.slot)
        self.no_motion = {k: [(f, mapping[s]) for f, s in fs] for k, fs in self.no_motion.items()}

    def drop_no_motion(self, k: int) -> list[int]:
        """Forget keyframe k's no-motion factors; their slots, for the solver to remove."""
        return [slot for _, slot in self.no_motion.pop(k, [])]

    def end_tracks_before(self, observed: list, first_kept: int) -> None:
        """For a solver that marginalises the keyframes before `first_kept`: the vision factors of the
        tracks in `observed` ((feature id, Track)) that observe such a keyframe stay in the graph as
        they are, to be marginalised with it, and their tracks end (a later observation of the feature
        starts a new track and factor, so that no observation enters twice). Tracks without a factor
        keep their observations from first_kept on."""
        for fid, tr in observed:
            if not tr.obs or tr.obs[0][0] >= first_kept:
                continue
            if tr.factor is None:
                tr.obs = [o for o in tr.obs if o[0] >= first_kept]
                tr.uv_first = tuple(tr.obs[0][1].tolist()) if tr.obs else None
            else:
                self._forget(tr.factor)
                tr.factor, tr.slot, tr.obs, tr.uv_first = None, None, [], None
            if not tr.obs and self.tracks.get(fid) is tr:
                del self.tracks[fid]  # also keeps self.tracks as small as the window
