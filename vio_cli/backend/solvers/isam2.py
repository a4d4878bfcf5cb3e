"""`--solver isam2` (default): full smoothing, one iSAM2 update per keyframe (Sec. VIII-B, Fig. 16),
plus `isam2.extra_iterations` further updates without new factors. Only the newest state is read
after each update (for the next prediction); the full estimate and its marginals are computed once,
at the end."""

from __future__ import annotations

import time

import gtsam
import numpy as np

from vio_cli.backend.config import RelinearizeThresholds
from vio_cli.backend.factors import B, V, X
from vio_cli.backend.graph import KeyframeFactors, KeyframeState
from vio_cli.backend.solvers.base import FinalEstimate, KeyframeAdded, Solver, SolveStep, graph_of, isam2_params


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
        self.num_factors = 0
        self._latest: KeyframeState | None = None
        # variables re-eliminated / relinearised per update (the cost drivers), time to read the newest
        self.reeliminated, self.relinearized, self.estimate_ms = [], [], []
        self.frozen = gtsam.KeyList()  # keys of the keyframes behind the relinearisation window
        self.num_frozen = 0  # keyframes in self.frozen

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
        result = self.isam.update(graph, update.values, params)
        for _ in range(self.cfg.isam2.extra_iterations):
            self.isam.update()
        t1 = time.perf_counter()
        self._latest = self._estimate(i)
        t2 = time.perf_counter()
        self.newest = i
        self.estimate_ms.append((t2 - t1) * 1e3)
        self.reeliminated.append(result.getVariablesReeliminated())
        self.relinearized.append(result.getVariablesRelinearized())
        self.num_factors += len(update.factors) - len(update.removed_slots)
        return KeyframeAdded(result.getNewFactorsIndices(), SolveStep((t2 - t0) * 1e3, self.num_factors))

    def estimate(self, i: int) -> KeyframeState:
        return self._latest if i == self.newest else self._estimate(i)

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
        if self.cfg.isam2.final_relinearizations > 0:
            est, cov = self._relinearized_estimate(n)
        else:
            est = self.isam.calculateEstimate()
            cov = np.array([self.isam.marginalCovariance(X(i)) for i in range(n)])
        final_ms = (time.perf_counter() - t0) * 1e3
        states = [KeyframeState(est.atPose3(X(i)), np.asarray(est.atVector(V(i))), est.atConstantBias(B(i)))
                  for i in range(n)]
        return FinalEstimate(states, cov, est, stats=dict(variables_reeliminated=np.array(self.reeliminated),
                                                          variables_relinearized=np.array(self.relinearized),
                                                          estimate_ms=np.array(self.estimate_ms),
                                                          final_estimate_ms=final_ms))

    def _relinearized_estimate(self, n: int) -> tuple[gtsam.Values, np.ndarray]:
        """isam2.final_relinearizations Gauss-Newton steps over iSAM2's whole graph from its estimate,
        every factor relinearised, and the pose marginals: a fresh iSAM2 (the configured
        factorization, threshold 0) given the whole graph at once is one batch elimination."""
        factors = self.isam.getFactorsUnsafe()
        graph = gtsam.NonlinearFactorGraph()
        for k in range(factors.size()):
            if factors.exists(k):  # the slots of removed factors are empty
                graph.push_back(factors.at(k))
        params = isam2_params(self.cfg, RelinearizeThresholds(0.0, 0.0, 0.0, 0.0, 0.0))
        params.relinearizeSkip = 1
        params.setOptimizationParams(gtsam.ISAM2GaussNewtonParams(0.0))  # back-substitute everything
        batch = gtsam.ISAM2(params)
        batch.update(graph, self.isam.calculateEstimate())
        for _ in range(self.cfg.isam2.final_relinearizations - 1):
            batch.update()
        return batch.calculateEstimate(), np.array([batch.marginalCovariance(X(i)) for i in range(n)])


SOLVER = Isam2Solver
