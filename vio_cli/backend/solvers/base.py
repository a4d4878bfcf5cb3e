"""The interface every solver implements; vio_cli.backend.optimize drives any of them.

Per keyframe the driver hands the solver what the keyframe adds to the graph (add_keyframe); the
solver updates its estimate (now, or later: a batch solver may wait for more keyframes) and says so
by returning a SolveStep. The driver then reads the real-time view of the keyframes solved for the
first time (estimate, marginal) and predicts the next keyframe from latest(). finish() returns the
final estimate of every keyframe.
"""

from __future__ import annotations

import functools
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable, Sequence

import gtsam
import numpy as np

from vio_cli.backend.config import OptimizeConfig, RelinearizeThresholds
from vio_cli.backend.graph import GraphBuilder, KeyframeFactors, KeyframeState


@dataclass(frozen=True)
class SolveStep:
    """One update of the estimate: its duration and the number of factors in the graph after it."""

    update_ms: float
    num_factors: int


@dataclass(frozen=True)
class KeyframeAdded:
    """The slots the graph gave the keyframe's new factors (by position in KeyframeFactors.factors),
    the update of the estimate that followed (None: not updated yet), and old slot -> new of the
    earlier factors where the solver renumbered them (None: unchanged)."""

    slots: Sequence[int]
    step: SolveStep | None
    renumbered: dict | None = None


@dataclass(frozen=True)
class FinalEstimate:
    """Every keyframe's final state and pose marginal; `values` holds the final values of the variables
    still in the solver (for the vision-factor summary); `stats`: solver diagnostics. The marginals are
    computed when first read (`pose_marginals`, once): an estimate the final health check replaces by its
    repair's is never written, and its marginals cost a walk of the Bayes tree per keyframe."""

    states: list  # KeyframeState per keyframe
    pose_marginals: Callable[[], np.ndarray]  # -> (N,6,6)
    values: gtsam.Values
    stats: dict = field(default_factory=dict)

    @functools.cached_property
    def pose_cov(self) -> np.ndarray:  # (N,6,6)
        return self.pose_marginals()


class Solver(ABC):
    """A MAP estimator of the keyframe states over the graph GraphBuilder builds."""

    def __init__(self, cfg: OptimizeConfig, graph: GraphBuilder):
        self.cfg = cfg
        self.graph = graph
        self.newest = -1  # the newest keyframe added

    @abstractmethod
    def add_keyframe(self, update: KeyframeFactors) -> KeyframeAdded:
        """Add keyframe update.index (the next one) to the graph, and update the estimate if it is time."""

    @abstractmethod
    def estimate(self, i: int) -> KeyframeState:
        """The current estimate of keyframe i (one whose real-time view is due, or the newest)."""

    def pose(self, i: int) -> gtsam.Pose3:
        """The current estimate of keyframe i's pose alone (what vision factors need)."""
        return self.estimate(i).pose

    def latest(self) -> KeyframeState:
        """The current estimate of the newest keyframe: the next keyframe is predicted from it."""
        return self.estimate(self.newest)

    @abstractmethod
    def marginal(self, key: int) -> np.ndarray:
        """The marginal covariance of variable `key` at the current estimate (tangent space)."""

    @abstractmethod
    def finish(self) -> FinalEstimate:
        """The final estimate of every keyframe, after the last add_keyframe."""

    # whether repair() is implemented: the health check's failed tests are only recorded otherwise
    repairs = False
    # whether finish() gives one joint estimate of every keyframe (a fixed-lag smoother's are each
    # keyframe's last one in its window): the final health check tests the IMU factors on it
    final_is_joint = True

    def repair(self, remove_slots: Sequence[int], whole: bool, start: gtsam.Values | None = None
               ) -> dict[int, int] | None:
        """The health check's repair (backend.health): remove the factors at `remove_slots`, then
        improve the estimate: with `whole`, solve the whole graph again from the current estimate (or from
        `start`: the final repair's, from the final estimate, nearer the optimum than the incremental one;
        only finish() follows it) with every factor relinearised; else a few steps that relinearise only
        what moved (cheap). Returns the new slot of every remaining factor (old -> new) when the solver
        renumbered them, else None."""
        raise NotImplementedError(f"{type(self).__name__} has no repair")


# Gauss-Newton wildfire: back-substitution stops at cliques whose solution changed less than this;
# without it, reading the newest state re-solves the whole trajectory at each step (GTSAM's default)
WILDFIRE_THRESHOLD = 0.01
# further isam.update() calls without new factors after each keyframe (the paper used ten iterations in
# all in Sec. VIII-B); 0: the relinearisation thresholds and the final relinearisation do that work
EXTRA_ITERATIONS = 0


def isam2_params(cfg: OptimizeConfig, thresholds: RelinearizeThresholds | None = None) -> gtsam.ISAM2Params:
    """ISAM2Params from the config's isam2 section (also the fixed-lag smoother's, with its own
    relinearisation thresholds)."""
    params = gtsam.ISAM2Params()
    per_type = gtsam.ISAM2ThresholdMap()
    for symbol, vector in (thresholds or cfg.isam2.relinearize_threshold).vectors().items():
        per_type.insert((symbol, np.asarray(vector, dtype=float)))
    params.setRelinearizeThreshold(per_type)
    params.relinearizeSkip = cfg.isam2.relinearize_skip
    params.setFactorization(cfg.isam2.factorization)
    params.setOptimizationParams(gtsam.ISAM2GaussNewtonParams(WILDFIRE_THRESHOLD))
    params.enablePartialRelinearizationCheck = cfg.isam2.partial_relinearization_check
    # a vision factor grown in place changes without iSAM2 relinearising it unless its cached
    # linear factor is dropped (ISAM2 reuses linearFactors_ for keys it does not relinearise)
    params.cacheLinearizedFactors = cfg.vision.growth != "affected-keys"
    params.findUnusedFactorSlots = cfg.vision.growth == "replace"
    return params


def levenberg_marquardt(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, max_iterations: int,
                        relative_error_tol: float = 1e-6) -> gtsam.Values:
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(max_iterations)
    params.setRelativeErrorTol(relative_error_tol)
    return gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()


def graph_of(factors: list) -> gtsam.NonlinearFactorGraph:
    graph = gtsam.NonlinearFactorGraph()
    for f in factors:
        graph.push_back(f)
    return graph
