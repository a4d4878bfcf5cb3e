"""The back end (Sec. IV, VI-D/E, VII): MAP estimation of every keyframe state x_i = [R_i, p_i, v_i, b_i].

`optimize(problem, config)` builds the factor graph keyframe by keyframe (backend.graph) and drives
the configured solver (backend.solvers) through it: add the keyframe, read the real-time view of the
keyframes the update solved for the first time (their pose estimate and marginal covariance, outside
the timed update: the paper's "current pose" of Fig. 8-9), check the newest estimate against the
limits, predict the next keyframe from it. At the end, every keyframe's final estimate and marginal.

Numerical failures (an indeterminant linear system, NaN, a bias or speed beyond `limits`) raise
BackendError naming the keyframe and the variable.
"""

from __future__ import annotations

import contextlib
import gc
import time
from typing import Callable

import gtsam
import numpy as np

from vio_cli.backend.checks import check_state
from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.errors import BackendError, describe_gtsam_error
from vio_cli.backend.factors import B, V, X, bias_vectors
from vio_cli.backend.graph import GraphBuilder, KeyframeFactors
from vio_cli.backend.health import (
    MAX_NO_MOTION_CHI2,
    HealthEvent,
    UpdateHealth,
    check_update,
    chi2,
    factor_values,
    final_inconsistency,
    imu_inconsistency,
    tested_vision_factors,
    vision_inconsistency,
)
from vio_cli.backend.problem import BackendProblem
from vio_cli.backend.solvers import solver_class
from vio_cli.data import OptimizeResult

ProgressFn = Callable[[int, int], None]
# GTSAM raises std::runtime_error as RuntimeError, std::out_of_range (a missing key) as IndexError
GTSAM_ERRORS = (RuntimeError, IndexError)
# a repair looks this far back for no-motion factors to drop, and none follows another within this
# time (a failure it could not mend is not retried at every keyframe: each repair solves the whole graph)
REPAIR_WINDOW_S = 5.0
REPAIR_COOLDOWN_S = 2.0
# m: a final estimate that fails the final test is re-solved (the final repair: Levenberg-Marquardt over
# the whole graph, then the final pass again); where its IMU factors still exceed their noise model and
# the re-solve moved no keyframe by more than this, the estimate is the optimum of its factors (the vision
# factors agree with it, no no-motion factor contradicts it), so the IMU was noisier there than its noise
# model says: a warning, not a failure. The final pass is one Gauss-Newton step, so a re-solve to
# convergence moves a right estimate a little (1.8 cm on the health tests' circle, 0.2 cm on the MH_03
# render of benchmarks/bench_end_to_end.py); the runaways the health check is for are off by metres.
FINAL_STABLE_SHIFT_M = 0.05


@contextlib.contextmanager
def _garbage_collector_paused():
    """Python's cyclic garbage collector scans every live object; the graph holds thousands of
    Python callbacks, so periodic full collections would make update times grow with the
    trajectory. Nothing here creates reference cycles, so pause it for the run."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _test_update(cfg: OptimizeConfig, graph: GraphBuilder, solver, update: KeyframeFactors) -> UpdateHealth:
    """The health check of the update that added `update` (backend.health.check_update)."""
    i = update.index
    tracks = tested_vision_factors([tr for _, tr in update.observed if tr.factor is not None])
    poses = {k for tr in tracks for k, _ in tr.obs}  # the keyframes of each factor's observations
    values = factor_values(solver, {max(i - 1, 0), i}, poses)
    return check_update(i, update.imu_factor, [tr.factor for tr in tracks], bool(update.no_motion),
                        values)


def _repair(graph: GraphBuilder, solver, i: int, whole: bool, window_s: float = REPAIR_WINDOW_S,
            start: gtsam.Values | None = None) -> list[str]:
    """Drop the no-motion factors of the last `window_s` that the estimate contradicts, then have
    the solver improve the estimate (Solver.repair; `whole`: re-solve the whole graph, from `start` where
    given); what was done, one line each."""
    kf_t = graph.keyframe_times
    actions, remove = [], []
    for k in sorted(graph.no_motion):
        if kf_t[i] - kf_t[k] > window_s * 1e9:
            continue
        values = factor_values(solver, (k - 1, k))
        worst = max(chi2(f, values) for f, _ in graph.no_motion[k])
        if worst > MAX_NO_MOTION_CHI2:
            remove += graph.drop_no_motion(k)
            actions.append(f"dropped the no-motion factors of keyframe {k} (chi2 {worst:.3g})")
    mapping = solver.repair(remove, whole, start)
    if mapping is not None:
        graph.remap_slots(mapping)
    actions.append("re-solved the whole graph" if whole else "relinearised what moved")
    return actions


def _final_values(states) -> gtsam.Values:
    values = gtsam.Values()
    for k, s in enumerate(states):
        values.insert(X(k), s.pose)
        values.insert(V(k), s.velocity)
        values.insert(B(k), s.bias)
    return values


def _final_test(graph: GraphBuilder, solver, final, imu_factors: list, kf_t: np.ndarray, events: list,
                health: dict):
    """The final estimate's consistency test (health.final_inconsistency), and its repair where it
    fails: drop the no-motion factors it contradicts, re-solve the whole graph and test again. Returns
    the estimate to write; raises BackendError where it stays inconsistent (exit 3), and records in
    `health` what it found and did (a warning line: pipeline.optimize.warn_recovered)."""
    vision = list(graph.vision_factors.values())
    before = _final_values(final.states)
    why = final_inconsistency(imu_factors, vision, before, kf_t)
    health["final_consistent"] = why is None
    if why is None:
        return final
    history = (f"; the health check failed at {len(events)} update(s), first at {events[0].describe()}" if events
               else "; every update passed the health check")
    if not solver.repairs:
        raise BackendError(f"the final estimate is inconsistent: {why}{history}")
    t0 = time.perf_counter()
    try:
        # from the final estimate (the final pass's Gauss-Newton step), not the incremental one: on the MH_03
        # render of bench_end_to_end.py its error is 4x lower, and Levenberg-Marquardt's 3 iterations from it
        # were two thirds of the repair's time
        actions = _repair(graph, solver, solver.newest, whole=True, window_s=np.inf, start=before)
        final = solver.finish()
    except GTSAM_ERRORS as exc:
        raise BackendError(f"the final estimate is inconsistent: {why}{history}; its repair failed: "
                           f"{describe_gtsam_error(exc, kf_t)}") from None
    after = _final_values(final.states)
    moved = float(max(np.linalg.norm(after.atPose3(X(k)).translation() - before.atPose3(X(k)).translation())
                      for k in range(len(final.states))))
    imu_after = imu_inconsistency(imu_factors, after, kf_t)
    vision_after = vision_inconsistency(vision, after, kf_t)
    dropped = [a for a in actions if a.startswith("dropped")]
    health["final_repair"] = {"failed": why, "actions": actions, "moved_m": moved,
                              "after": imu_after or vision_after or "consistent",
                              "ms": (time.perf_counter() - t0) * 1e3}
    if imu_after is None and vision_after is None:
        health["final_consistent"] = True
        return final
    if vision_after is None and not dropped and moved <= FINAL_STABLE_SHIFT_M:
        health["final_warning"] = (f"the IMU factors exceed their noise model at the optimum: {imu_after}; re-solved "
                                   f"from scratch the estimate moves {100 * moved:.1f} cm, and its vision factors "
                                   f"agree with it")
        return final
    raise BackendError(f"the final estimate is inconsistent: {why}{history}; re-solved "
                       f"({', '.join(actions)}; it moved up to {moved:.3g} m) it still is: "
                       f"{imu_after or vision_after}")


class Estimator:
    """The back end keyframe by keyframe: `add_keyframe(i)` adds keyframe i of the graph builder's keyframes
    (their data may grow while it runs: GraphBuilder.extend, for `vio run` streaming keyframes from the
    front end), `result()` the final estimate. `optimize` runs it over a whole problem."""

    def __init__(self, problem: BackendProblem, cfg: OptimizeConfig, progress: ProgressFn | None = None,
                 on_update: Callable[[int, object], None] | None = None):
        self.cfg, self.progress, self.on_update = cfg, progress, on_update
        self.graph = GraphBuilder(problem, cfg)
        self.solver = solver_class(cfg.solver)(cfg, self.graph)
        self.steps_kf, self.steps_factors, self.steps_ms = [], [], []
        self.realtime_ms, self.check_ms, self.repair_ms = [], [], []
        self.newest_pose, self.newest_cov = [], []
        self.imu_factors, self.events = [], []
        self.latest = None
        self.next_repair_ns = -np.inf
        self.num_added = 0

    def add_keyframe(self, i: int) -> None:
        """Add keyframe i (the next one), solve, check and read the real-time view."""
        cfg, graph, solver = self.cfg, self.graph, self.solver
        kf_t = graph.keyframe_times
        where = f"keyframe {i} (t = {kf_t[i]} ns)"
        update = graph.keyframe(i, self.latest)
        if update.imu_factor is not None:
            self.imu_factors.append(update.imu_factor)
        try:
            added = solver.add_keyframe(update)
        except GTSAM_ERRORS as exc:
            raise BackendError(f"{where}: {describe_gtsam_error(exc, kf_t)}") from None
        if added.renumbered is not None:
            graph.remap_slots(added.renumbered)
        graph.assign_slots(update, added.slots)
        if added.step is not None:
            self.steps_kf.append(i)
            self.steps_factors.append(added.step.num_factors)
            self.steps_ms.append(added.step.update_ms)
            t0 = time.perf_counter()
            spent_repairing = 0.0
            if cfg.health.enabled:
                try:
                    health = _test_update(cfg, graph, solver, update)
                    if not health.ok:
                        event = HealthEvent(i, int(kf_t[i]), health.failed)
                        if solver.repairs:
                            # the cheap repair first; the whole graph where it did not pass, at most
                            # once per REPAIR_COOLDOWN_S
                            t_repair = time.perf_counter()
                            event.actions = _repair(graph, solver, i, whole=False)
                            event.recovered = _test_update(cfg, graph, solver, update).ok
                            if not event.recovered and kf_t[i] >= self.next_repair_ns:
                                event.actions += _repair(graph, solver, i, whole=True)
                                event.recovered = _test_update(cfg, graph, solver, update).ok
                                self.next_repair_ns = kf_t[i] + REPAIR_COOLDOWN_S * 1e9
                            spent_repairing = time.perf_counter() - t_repair
                            event.repair_ms = spent_repairing * 1e3
                        self.events.append(event)
                except GTSAM_ERRORS as exc:
                    raise BackendError(f"{where}: health check: {describe_gtsam_error(exc, kf_t)}") from None
            self.check_ms.append((time.perf_counter() - t0 - spent_repairing) * 1e3)
            self.repair_ms.append(spent_repairing * 1e3)
            t0 = time.perf_counter()
            try:  # the real-time view of the keyframes solved for the first time
                for k in range(len(self.newest_pose), i + 1):
                    self.newest_pose.append(solver.estimate(k).pose)
                    self.newest_cov.append(solver.marginal(X(k)))
            except GTSAM_ERRORS as exc:
                raise BackendError(f"{where}: marginal covariance: {describe_gtsam_error(exc, kf_t)}") from None
            self.realtime_ms.append((time.perf_counter() - t0) * 1e3)
            if self.on_update is not None:
                self.on_update(i, solver)
        self.latest = solver.latest()
        check_state(i, int(kf_t[i]), self.latest, cfg)
        self.num_added = i + 1
        if self.progress is not None:
            self.progress(i + 1, graph.num_keyframes)

    def result(self) -> OptimizeResult:
        """The final estimate of the keyframes added (and its test: _final_test)."""
        cfg, graph, solver, events = self.cfg, self.graph, self.solver, self.events
        kf_t, n = graph.keyframe_times, self.num_added
        try:
            final = solver.finish()
        except GTSAM_ERRORS as exc:
            raise BackendError(f"final marginals: {describe_gtsam_error(exc, kf_t)}") from None
        health = {"enabled": cfg.health.enabled, "failed_updates": len(events),
                  "repaired": sum(e.recovered for e in events), "events": [e.as_dict() for e in events]}
        if cfg.health.enabled and solver.final_is_joint:
            final = _final_test(graph, solver, final, self.imu_factors, kf_t, events, health)
        biases = [bias_vectors(s.bias) for s in final.states]
        return OptimizeResult(
            t_ns=np.asarray(kf_t[:n], np.int64), R=np.array([s.pose.rotation().matrix() for s in final.states]),
            p=np.array([s.pose.translation() for s in final.states]), v=np.array([s.velocity for s in final.states]),
            bias_gyro=np.array([b[0] for b in biases]), bias_acc=np.array([b[1] for b in biases]),
            pose_cov=final.pose_cov, timing_keyframe=np.array(self.steps_kf),
            timing_num_factors=np.array(self.steps_factors), timing_update_ms=np.array(self.steps_ms),
            pose_cov_newest=np.array(self.newest_cov),
            R_newest=np.array([q.rotation().matrix() for q in self.newest_pose]),
            p_newest=np.array([q.translation() for q in self.newest_pose]),
            stats=dict(smart_factors=graph.num_vision_factors, keyframes=n, still_keyframes=graph.num_still_keyframes,
                       **graph.vision_summary(final.values),
                       covariance_ms=np.array(self.realtime_ms), **final.stats),
            timing_check_ms=np.array(self.check_ms), timing_repair_ms=np.array(self.repair_ms), health=health)


def optimize(problem: BackendProblem, cfg: OptimizeConfig, progress: ProgressFn | None = None,
             on_update: Callable[[int, object], None] | None = None) -> OptimizeResult:
    """Run the back end on `problem`; `progress(i, n)` is called after each keyframe, and
    `on_update(i, solver)` after each solver step at keyframe i (studies read the whole current estimate
    there with solver.estimate(k), e.g. the paper's Fig. 10 history of the smoothed biases)."""
    estimator = Estimator(problem, cfg, progress, on_update)
    with _garbage_collector_paused():
        for i in range(estimator.graph.num_keyframes):
            estimator.add_keyframe(i)
        return estimator.result()
