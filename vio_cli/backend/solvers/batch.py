"""`--solver batch`: Levenberg-Marquardt over the whole graph (the paper's Fig. 6-7 reference),
re-solved every REOPTIMIZE_EVERY keyframes (warm-started) so that new keyframes start from a
good prediction, and once more at the last keyframe. A keyframe's real-time view is taken after the
first solve that included it."""

from __future__ import annotations

import time

import gtsam
import numpy as np

from vio_cli.backend.factors import X
from vio_cli.backend.graph import KeyframeFactors, KeyframeState
from vio_cli.backend.solvers.base import FinalEstimate, KeyframeAdded, Solver, SolveStep, levenberg_marquardt

# every keyframe is the paper's Fig. 6 batch curve; on EuRoC V1_02 with the real IMU, 5 or 10 keyframes
# of dead reckoning between solves already start LM outside its basin (it stalls at the prediction)
REOPTIMIZE_EVERY = 1
# Levenberg-Marquardt's stop (also the visual-inertial initialiser's refinement): converged long before
# 100 iterations from a warm start
BATCH_MAX_ITERATIONS = 100
BATCH_RELATIVE_ERROR_TOL = 1e-6


class BatchSolver(Solver):
    def __init__(self, cfg, graph):
        super().__init__(cfg, graph)
        self.factors = gtsam.NonlinearFactorGraph()
        self.values = gtsam.Values()
        self._marginals: gtsam.Marginals | None = None  # of the last solve, made when first asked for

    def _levenberg_marquardt(self) -> gtsam.Values:
        return levenberg_marquardt(self.factors, self.values, BATCH_MAX_ITERATIONS, BATCH_RELATIVE_ERROR_TOL)

    def add_keyframe(self, update: KeyframeFactors) -> KeyframeAdded:
        i = update.index
        for slot in update.removed_slots:  # vision.growth = replace: drop the old copy of a grown factor
            self.factors.remove(slot)
        first_slot = self.factors.size()
        for f in update.factors:
            self.factors.push_back(f)
        slots = range(first_slot, first_slot + len(update.factors))
        self.values.insert(update.values)
        self.newest = i
        if i % REOPTIMIZE_EVERY != 0 and i != self.graph.num_keyframes - 1:
            return KeyframeAdded(slots, None)
        t0 = time.perf_counter()
        self.values = self._levenberg_marquardt()
        self._marginals = None
        return KeyframeAdded(slots, SolveStep((time.perf_counter() - t0) * 1e3, self.factors.nrFactors()))

    repairs = True

    def repair(self, remove_slots, whole: bool, start=None) -> None:  # (its estimate is the batch optimum)
        for slot in remove_slots:
            self.factors.remove(slot)  # its slot stays, empty: the others keep theirs
        self.values = self._levenberg_marquardt()
        self._marginals = None
        return None

    def estimate(self, i: int) -> KeyframeState:
        return KeyframeState.from_values(self.values, i)

    def marginal(self, key: int) -> np.ndarray:
        if self._marginals is None:
            self._marginals = gtsam.Marginals(self.factors, self.values)
        return self._marginals.marginalCovariance(key)

    def finish(self) -> FinalEstimate:
        n = self.newest + 1
        factors, values = self.factors, self.values

        def pose_marginals() -> np.ndarray:
            marginals = gtsam.Marginals(factors, values)
            return np.array([marginals.marginalCovariance(X(i)) for i in range(n)])

        return FinalEstimate([self.estimate(i) for i in range(n)], pose_marginals, values)


SOLVER = BatchSolver
