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

import numpy as np

from vio_cli.backend.checks import check_state
from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.errors import BackendError, describe_gtsam_error
from vio_cli.backend.factors import X, bias_vectors
from vio_cli.backend.graph import GraphBuilder
from vio_cli.backend.problem import BackendProblem
from vio_cli.backend.solvers import solver_class
from vio_cli.data import OptimizeResult

ProgressFn = Callable[[int, int], None]
# GTSAM raises std::runtime_error as RuntimeError, std::out_of_range (a missing key) as IndexError
GTSAM_ERRORS = (RuntimeError, IndexError)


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


def optimize(problem: BackendProblem, cfg: OptimizeConfig, progress: ProgressFn | None = None,
             on_update: Callable[[int, object], None] | None = None) -> OptimizeResult:
    """Run the back end on `problem`; `progress(i, n)` is called after each keyframe, and
    `on_update(i, solver)` after each solver step at keyframe i (studies read the whole current estimate
    there with solver.estimate(k), e.g. the paper's Fig. 10 history of the smoothed biases)."""
    graph = GraphBuilder(problem, cfg)
    solver = solver_class(cfg.solver)(cfg, graph)
    kf_t = graph.keyframe_times
    n = graph.num_keyframes
    steps_kf, steps_factors, steps_ms, realtime_ms = [], [], [], []
    newest_pose, newest_cov = [], []
    latest = None
    with _garbage_collector_paused():
        for i in range(n):
            where = f"keyframe {i} (t = {kf_t[i]} ns)"
            update = graph.keyframe(i, latest)
            try:
                added = solver.add_keyframe(update)
            except GTSAM_ERRORS as exc:
                raise BackendError(f"{where}: {describe_gtsam_error(exc, kf_t)}") from None
            graph.assign_slots(update, added.slots)
            if added.step is not None:
                steps_kf.append(i)
                steps_factors.append(added.step.num_factors)
                steps_ms.append(added.step.update_ms)
                t0 = time.perf_counter()
                try:  # the real-time view of the keyframes solved for the first time
                    for k in range(len(newest_pose), i + 1):
                        newest_pose.append(solver.estimate(k).pose)
                        newest_cov.append(solver.marginal(X(k)))
                except GTSAM_ERRORS as exc:
                    raise BackendError(f"{where}: marginal covariance: {describe_gtsam_error(exc, kf_t)}") from None
                realtime_ms.append((time.perf_counter() - t0) * 1e3)
                if on_update is not None:
                    on_update(i, solver)
            latest = solver.latest()
            check_state(i, int(kf_t[i]), latest, cfg)
            if progress is not None:
                progress(i + 1, n)
        try:
            final = solver.finish()
        except GTSAM_ERRORS as exc:
            raise BackendError(f"final marginals: {describe_gtsam_error(exc, kf_t)}") from None
    biases = [bias_vectors(s.bias) for s in final.states]
    return OptimizeResult(
        t_ns=np.asarray(kf_t[:n], np.int64), R=np.array([s.pose.rotation().matrix() for s in final.states]),
        p=np.array([s.pose.translation() for s in final.states]), v=np.array([s.velocity for s in final.states]),
        bias_gyro=np.array([b[0] for b in biases]), bias_acc=np.array([b[1] for b in biases]),
        pose_cov=final.pose_cov, timing_keyframe=np.array(steps_kf), timing_num_factors=np.array(steps_factors),
        timing_update_ms=np.array(steps_ms), pose_cov_newest=np.array(newest_cov),
        R_newest=np.array([q.rotation().matrix() for q in newest_pose]),
        p_newest=np.array([q.translation() for q in newest_pose]),
        stats=dict(smart_factors=graph.num_vision_factors, keyframes=n, still_keyframes=graph.num_still_keyframes,
                   **graph.vision_summary(final.values),
                   covariance_ms=np.array(realtime_ms), **final.stats))
