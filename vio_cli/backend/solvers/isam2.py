"""`--solver isam2` (default): full smoothing, one iSAM2 update per keyframe (Sec. VIII-B, Fig. 16),
plus EXTRA_ITERATIONS (solvers/base.py) further updates without new factors. Only the newest state is read
after each update (for the next prediction); the full estimate and its marginals are computed once,
at the end."""

from __future__ import annotations

import time
from dataclasses import replace

import gtsam
import numpy as np

from vio_cli.backend.config import RelinearizeThresholds
from vio_cli.backend.factors import B, V, X
from vio_cli.backend.graph import KeyframeFactors, KeyframeState
from vio_cli.backend.solvers.base import (
    EXTRA_ITERATIONS,
    FinalEstimate,
    KeyframeAdded,
    Solver,
    SolveStep,
    graph_of,
    isam2_params,
    levenberg_marquardt,
)

# Gauss-Newton steps of a repair that is not `whole`
REPAIR_STEPS = 3
# for this long after the first keyframe every moving update is followed by a relinearising one (as
# isam2.relinearize_when_moved does after an update that moved the new keyframe): the initial state, above
# all a visual-inertial one (scale, gravity and velocity from the first seconds), is a poor linearisation
# point for the states the first updates move, and relinearize_skip would leave them there for 10 updates
SETTLING_S = 3.0
# Levenberg-Marquardt iterations of a whole repair (the graph re-solved from the current estimate): it
# starts near the solution, so a few steps suffice and a repair stays cheap
REPAIR_ITERATIONS = 10
# ... and its stop: the smart factors re-triangulate their landmarks at each evaluation of the error, which
# makes the cost noisy at about 1e-5 of itself near the optimum. Below that, every further step is refused
# until lambda reaches its upper bound: on the MH_03 fisheye render of bench_end_to_end.py, 14 of the final
# repair's 16 trials (each a linearisation and elimination of the whole graph; 1.5 of its 1.8 s), to move
# the estimate by 1 micrometre
REPAIR_RELATIVE_ERROR_TOL = 1e-4


def local_map_ordering(i: int, span: int) -> gtsam.KeyGroupMap:
    """ISAM2UpdateParams.constrainedKeys for keyframe i with a local map (vision.max_track_span =
    span > 0): the re-eliminated variables in coarse time order, those older than the span first
    (group 0, the default of unlisted keys), then the older half of the span, the newer half, the
    new state last. iSAM2's own constraint (only the keys of new and removed factors last, the rest
    free for CCOLAMD) lets a recent variable that is re-eliminated but not observed sink below older
    ones, and the next update observing it re-eliminates those too, so the update time would grow
    along the trajectory (benchmarks/bench_optimize.py). iSAM2 drops the keys it does not
    re-eliminate from these groups."""
    groups = gtsam.KeyGroupMap()
    for k in range(max(0, i - span), i + 1):
        group = 3 if k == i else 2 if 2 * (i - k) < span else 1
        for key in (X(k), V(k), B(k)):
            groups.insert2(key, group)
    return groups


class Isam2Solver(Solver):
    def __init__(self, cfg, graph):
        super().__init__(cfg, graph)
        self.isam = gtsam.ISAM2(isam2_params(cfg))
        self.final_start: gtsam.Values | None = None  # the final repair's result, where the final pass starts
        self.num_factors = 0
        self._latest: KeyframeState | None = None
        # variables re-eliminated / relinearised per update (the cost drivers), time to read the newest
        self.reeliminated, self.relinearized, self.estimate_ms = [], [], []
        self.relinearized_when_moved = 0  # updates followed by a relinearising one (isam2.relinearize_when_moved)
        self.frozen = gtsam.KeyList()  # keys of the keyframes behind the relinearisation window
        self.num_frozen = 0  # keyframes in self.frozen
        self.by_slot: dict[int, object] = {}  # the factors in iSAM2, by slot (to rebuild it)
        self.fell_back_to_qr_at: int | None = None  # keyframe where CHOLESKY met an indeterminate system

    def add_keyframe(self, update: KeyframeFactors) -> KeyframeAdded:
        i = update.index
        params = gtsam.ISAM2UpdateParams()
        if update.grown:
            affected: dict[int, set] = {}
            for slot, key in update.grown:
                affected.setdefault(slot, set()).add(key)
            params.newAffectedKeys = affected
        if update.removed_slots:
            params.removeFactorIndices = update.removed_slots
        span = self.cfg.vision.max_track_span
        if span > 0 and i > 0:
            params.constrainedKeys = local_map_ordering(i, span)
        window_s = self.cfg.isam2.relinearize_window_s
        if window_s > 0:
            kf_t = self.graph.keyframe_times
            while kf_t[i] - kf_t[self.num_frozen] > window_s * 1e9:
                for key in (X(self.num_frozen), V(self.num_frozen), B(self.num_frozen)):
                    self.frozen.push_back(key)
                self.num_frozen += 1
            if self.num_frozen:
                params.noRelinKeys = self.frozen
        graph = graph_of(update.factors)
        t0 = time.perf_counter()
        renumbered = None
        try:
            result = self.isam.update(graph, update.values, params)
            slots = list(result.getNewFactorsIndices())
            for slot in update.removed_slots:
                del self.by_slot[slot]
        except RuntimeError as exc:
            if self.cfg.isam2.factorization != "CHOLESKY" or "ndetermina" not in str(exc):
                raise
            result, slots, renumbered = self._refactor_with_qr(update)
        self.by_slot.update(zip(slots, update.factors))
        for _ in range(EXTRA_ITERATIONS):
            self.isam.update()
        t1 = time.perf_counter()
        self._latest = self._estimate(i)
        # (a still keyframe's states stay where its no-motion factors hold them: nothing to relinearise)
        settling = (not update.no_motion
                    and self.graph.keyframe_times[i] - self.graph.keyframe_times[0] < SETTLING_S * 1e9)
        if self.cfg.isam2.relinearize_when_moved and (settling or self._moved_beyond_thresholds(update.values, i)):
            extra = gtsam.ISAM2UpdateParams()
            extra.force_relinearize = True
            if span > 0 and i > 0:  # the same elimination order as the update's (local_map_ordering)
                extra.constrainedKeys = local_map_ordering(i, span)
            if self.num_frozen:
                extra.noRelinKeys = self.frozen
            self.isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), extra)
            self._latest = self._estimate(i)
            self.relinearized_when_moved += 1
        t2 = time.perf_counter()
        self.newest = i
        self.estimate_ms.append((t2 - t1) * 1e3)
        self.reeliminated.append(result.getVariablesReeliminated())
        self.relinearized.append(result.getVariablesRelinearized())
        self.num_factors += len(update.factors) - len(update.removed_slots)
        return KeyframeAdded(slots, SolveStep((t2 - t0) * 1e3, self.num_factors), renumbered)

    def _refactor_with_qr(self, update: KeyframeFactors):
        """CHOLESKY met an indeterminate system: the information of a real IMU's tiny noise densities
        and bias walks spans many orders of magnitude, and Cholesky squares the condition number. Go on
        with QR from here: a fresh iSAM2 given every factor (the update's included) at the linearisation
        point. Returns its result, the slots of the update's factors and old slot -> new of the others.
        HESSIAN vision factors are made again in JACOBIAN_SVD form (the same cost, eq. 55 and 83): QR cannot
        eliminate their singular Schur complements."""
        self.cfg = replace(self.cfg, isam2=replace(self.cfg.isam2, factorization="QR"))
        self.fell_back_to_qr_at = update.index
        if self.cfg.vision.linearization_mode == "HESSIAN":
            self.cfg = replace(self.cfg, vision=replace(self.cfg.vision, linearization_mode="JACOBIAN_SVD"))
            copies = self.graph.remake_vision_factors("JACOBIAN_SVD")
            self.by_slot = {s: copies.get(id(f), f) for s, f in self.by_slot.items()}
            update.factors[:] = [copies.get(id(f), f) for f in update.factors]
        for slot in update.removed_slots:
            self.by_slot.pop(slot, None)
        graph, mapping = self._graph()
        first = graph.size()
        for f in update.factors:
            graph.push_back(f)
        values = self.isam.getLinearizationPoint()
        if not values.exists(X(update.index)):  # the failed update had not inserted its variables yet
            values.insert(update.values)
        self.isam = gtsam.ISAM2(isam2_params(self.cfg))
        self.by_slot = {mapping[s]: f for s, f in self.by_slot.items()}
        result = self.isam.update(graph, values)
        return result, list(range(first, first + len(update.factors))), mapping

    def estimate(self, i: int) -> KeyframeState:
        return self._latest if i == self.newest else self._estimate(i)

    def _moved_beyond_thresholds(self, linearized: gtsam.Values, i: int) -> bool:
        """Whether the update moved the new keyframe's estimate from its linearisation point (its
        prediction) by more than a relinearisation threshold."""
        thr = self.cfg.isam2.relinearize_threshold
        est = self._latest
        pose = linearized.atPose3(X(i)).between(est.pose)
        return (np.linalg.norm(gtsam.Rot3.Logmap(pose.rotation())) > thr.rotation
                or np.linalg.norm(pose.translation()) > thr.position
                or np.linalg.norm(est.velocity - linearized.atVector(V(i))) > thr.velocity)

    repairs = True

    def _graph(self, skip=frozenset()) -> tuple[gtsam.NonlinearFactorGraph, dict[int, int]]:
        """iSAM2's factors as one graph in slot order (those at `skip` left out), and the index of each
        in it (old slot -> new)."""
        graph, mapping = gtsam.NonlinearFactorGraph(), {}
        for k in sorted(self.by_slot):
            if k not in skip:
                mapping[k] = graph.size()
                graph.push_back(self.by_slot[k])
        return graph, mapping

    def pose(self, i: int) -> gtsam.Pose3:
        return self._latest.pose if i == self.newest else self.isam.calculateEstimatePose3(X(i))

    def repair(self, remove_slots, whole: bool, start: gtsam.Values | None = None) -> dict[int, int] | None:
        """Not `whole`: remove the factors and take REPAIR_STEPS updates that check the variables of the
        relinearisation window for relinearisation, i.e. Gauss-Newton steps relinearising what moved
        beyond the thresholds, at about the cost of as many updates. `whole`: Levenberg-Marquardt
        over the whole graph from iSAM2's estimate (a Gauss-Newton step from a run-away estimate can
        overshoot; LM's damping does not), then a fresh iSAM2 given the graph at LM's result: one batch
        elimination, every factor linearised there. The new iSAM2 numbers the factors in order, so old
        slot -> new is the position in the rebuilt graph. With `start` (the final repair) the final pass
        of finish() is that fresh iSAM2."""
        if not whole:
            for step in range(REPAIR_STEPS):
                params = gtsam.ISAM2UpdateParams()
                params.force_relinearize = True
                if self.num_frozen:
                    params.noRelinKeys = self.frozen
                if step == 0 and remove_slots:
                    params.removeFactorIndices = list(remove_slots)
                self.isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), params)
            self.num_factors -= len(remove_slots)
            for slot in remove_slots:
                del self.by_slot[slot]
            self._latest = self._estimate(self.newest)
            return None
        graph, mapping = self._graph(frozenset(remove_slots))
        self.by_slot = {mapping[s]: f for s, f in self.by_slot.items() if s in mapping}
        self.num_factors = graph.size()
        values = levenberg_marquardt(graph, self.isam.calculateEstimate() if start is None else start,
                                     REPAIR_ITERATIONS, REPAIR_RELATIVE_ERROR_TOL)
        if start is not None and self.cfg.isam2.final_relinearizations > 0:
            # the final repair: finish() follows, and its final pass linearises the whole graph at LM's result
            # (a fresh iSAM2 here would be one batch elimination more: 0.13 s on the MH_03 fisheye render)
            self.isam, self.final_start = None, values
            self._latest = KeyframeState.from_values(values, self.newest)
            return mapping
        self.isam = gtsam.ISAM2(isam2_params(self.cfg))
        self.isam.update(graph, values)
        self._latest = self._estimate(self.newest)
        return mapping

    def _estimate(self, i: int) -> KeyframeState:
        """The estimate of keyframe i only: calculateEstimate() of everything back-substitutes the
        whole trajectory and would make each step O(N)."""
        isam = self.isam
        return KeyframeState(isam.calculateEstimatePose3(X(i)), np.asarray(isam.calculateEstimateVector(V(i))),
                             isam.calculateEstimateConstantBias(B(i)))

    def marginal(self, key: int) -> np.ndarray:
        return self.isam.marginalCovariance(key)

    def finish(self) -> FinalEstimate:
        n = self.newest + 1
        t0 = time.perf_counter()
        isam = self._relinearized() if self.cfg.isam2.final_relinearizations > 0 else self.isam
        est = isam.calculateEstimate()
        final_ms = (time.perf_counter() - t0) * 1e3
        written = self.cfg.output.smoothed_covariance

        def pose_marginals() -> np.ndarray:
            # the final marginals are for covariance_smoothed.csv alone, and each costs a walk of the Bayes tree
            # (a sixth of the whole optimize on 40 s of 5 Hz keyframes): only when it is written
            return (np.array([isam.marginalCovariance(X(i)) for i in range(n)]) if written
                    else np.full((n, 6, 6), np.nan))

        states = [KeyframeState.from_values(est, i) for i in range(n)]
        return FinalEstimate(states, pose_marginals, est, stats=dict(variables_reeliminated=np.array(self.reeliminated),
                                                          variables_relinearized=np.array(self.relinearized),
                                                          estimate_ms=np.array(self.estimate_ms),
                                                          relinearized_when_moved=self.relinearized_when_moved,
                                                          fell_back_to_qr_at=self.fell_back_to_qr_at,
                                                          final_estimate_ms=final_ms))

    def _relinearized(self) -> gtsam.ISAM2:
        """isam2.final_relinearizations Gauss-Newton steps over iSAM2's whole graph from its estimate (or
        the final repair's), every factor relinearised: a fresh iSAM2 (the configured factorization,
        threshold 0) given the whole graph at once is one batch elimination. Its marginals are those of
        the last step's linearisation point."""
        graph, _ = self._graph()
        params = isam2_params(self.cfg, RelinearizeThresholds(0.0, 0.0, 0.0, 0.0, 0.0))
        params.relinearizeSkip = 1
        params.setOptimizationParams(gtsam.ISAM2GaussNewtonParams(0.0))  # back-substitute everything
        batch = gtsam.ISAM2(params)
        batch.update(graph, self.isam.calculateEstimate() if self.final_start is None else self.final_start)
        for _ in range(self.cfg.isam2.final_relinearizations - 1):
            batch.update()
        return batch


SOLVER = Isam2Solver
