"""`--solver fixed-lag`: the back end over a sliding window of `fixed_lag.lag_s` seconds.

gtsam.IncrementalFixedLagSmoother runs iSAM2 (with the isam2 section's parameters) on the keyframes of
the last `lag_s` seconds; at each update the variables older than (newest - lag_s) are eliminated
first and marginalised (ISAM2::marginalizeLeaves): the factors on them are replaced by their Gaussian
marginal on the remaining variables, linearised at the current linearisation point, whose variables
iSAM2 then never relinearises again. Each update costs O(window), not O(trajectory).

A vision factor that observes a leaving keyframe must not outlive it: growing it later (remove and
re-add with the new observation) would re-reference the marginalised pose, which no longer exists. So
before the update that marginalises the keyframe, such a factor is left in the graph for the smoother
to marginalise with it: what it knew about the keyframes that stay is kept in the marginal, and the
feature's later observations start a new track (each observation is used once). Removing the factor
and rebuilding it from its in-window observations instead would leave the marginal without any vision
information, and the window drifts. For the same reason the lag must exceed the longest feature gap,
and vision.max_track_span does not apply (backend.graph).

A keyframe that left the window keeps its estimate and pose marginal of the last update it was in
the window (no later smoothing reaches it); keyframes still in the window at the end get the final ones.
"""

from __future__ import annotations

import time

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
)

# in place of isam2.relinearize_threshold: a leaving keyframe's factors are marginalised at its
# linearisation point, which then stays in the window's prior for good, so the window is kept tightly
# linearised, 1 cm and 10 mrad everywhere (cheap: it is short; benchmarks/bench_fixed_lag.py)
RELINEARIZE_THRESHOLD = RelinearizeThresholds(rotation=0.01, position=0.01, velocity=0.01, bias_acc=0.01,
                                              bias_gyro=0.01)


class FixedLagSolver(Solver):
    final_is_joint = False

    def __init__(self, cfg, graph):
        super().__init__(cfg, graph)
        self.lag = cfg.fixed_lag.lag_s
        kf_t = graph.keyframe_times
        # smoother timestamps in seconds since the first keyframe (float64: exact to ~1e-12 s)
        self.t_s = (kf_t - kf_t[0]) * 1e-9
        self.smoother = gtsam.IncrementalFixedLagSmoother(
            self.lag, isam2_params(cfg, RELINEARIZE_THRESHOLD))
        n = graph.num_keyframes
        self.observed_at: list[list] = []  # (feature id, Track) observed at each keyframe
        self.first_in_window = 0
        self.final_states: list[KeyframeState | None] = [None] * n  # of the keyframes that left the window
        self.final_cov = np.full((n, 6, 6), np.nan)
        self._latest: KeyframeState | None = None
        self.readout_ms, self.prune_ms, self.window_variables, self.factors_removed, self.reeliminated = \
            [], [], [], [], []

    def _smoother_estimate(self, i: int) -> KeyframeState:
        """The estimate of keyframe i only (the window's back-substitution stops at unchanged cliques)."""
        s = self.smoother
        return KeyframeState(s.calculateEstimatePose3(X(i)), np.asarray(s.calculateEstimateVector(V(i))),
                             s.calculateEstimateConstantBias(B(i)))

    def add_keyframe(self, update: KeyframeFactors) -> KeyframeAdded:
        i = update.index
        self.observed_at.append(update.observed)
        # the keyframes this update marginalises: exactly the smoother's rule
        # (IncrementalFixedLagSmoother::findKeysBefore(newest - lag), strictly older)
        first_kept = self.first_in_window
        while first_kept < i and self.t_s[first_kept] < self.t_s[i] - self.lag:
            first_kept += 1
        leaving = range(self.first_in_window, first_kept)
        t0 = time.perf_counter()
        for k in leaving:  # their last moment in the window
            self.final_states[k] = self._smoother_estimate(k)
            self.final_cov[k] = self.smoother.marginalCovariance(X(k))
        t1 = time.perf_counter()
        observed = {id(tr): (fid, tr) for k in leaving for fid, tr in self.observed_at[k]}
        self.graph.end_tracks_before(list(observed.values()), first_kept)
        for k in leaving:
            self.observed_at[k] = []  # never needed again: keeps the bookkeeping O(window)
        graph = graph_of(update.factors)
        stamps = {key: float(self.t_s[i]) for key in (X(i), V(i), B(i))}
        t2 = time.perf_counter()
        self.smoother.update(graph, update.values, stamps, list(update.removed_slots))
        result = self.smoother.getISAM2Result()  # before the extra updates overwrite it
        slots = result.getNewFactorsIndices()
        self.reeliminated.append(result.getVariablesReeliminated())
        for _ in range(EXTRA_ITERATIONS):
            self.smoother.update()
        self._latest = self._smoother_estimate(i)
        t3 = time.perf_counter()
        self.newest = i
        self.first_in_window = first_kept
        self.readout_ms.append((t1 - t0) * 1e3)
        self.prune_ms.append((t2 - t1) * 1e3)
        self.window_variables.append(len(self.smoother.timestamps()))
        self.factors_removed.append(len(update.removed_slots))
        return KeyframeAdded(slots, SolveStep((t3 - t2) * 1e3, self.smoother.getFactors().nrFactors()))

    def estimate(self, i: int) -> KeyframeState:
        return self._latest if i == self.newest else self._smoother_estimate(i)

    def marginal(self, key: int) -> np.ndarray:
        return self.smoother.marginalCovariance(key)

    def finish(self) -> FinalEstimate:
        est = self.smoother.calculateEstimate()
        n = self.newest + 1
        states, cov = list(self.final_states[:n]), self.final_cov[:n].copy()
        for k in range(self.first_in_window, n):
            states[k] = KeyframeState.from_values(est, k)
            cov[k] = self.smoother.marginalCovariance(X(k))
        return FinalEstimate(states, lambda: cov, est, stats=dict(
            window_keyframes_final=n - self.first_in_window, window_variables=np.array(self.window_variables),
            factors_removed=np.array(self.factors_removed), variables_reeliminated=np.array(self.reeliminated),
            leaving_readout_ms=np.array(self.readout_ms), prune_ms=np.array(self.prune_ms)))


SOLVER = FixedLagSolver
