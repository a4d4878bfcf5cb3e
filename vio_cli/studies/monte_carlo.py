"""The paper's Sec. VIII-A1 (Fig. 7, 8): the accuracy of iSAM2 against batch smoothing over Monte Carlo
runs of the paper's simulation, and the real-time pose errors with their 3-sigma bounds.

One run (a seed of `vio simulate`'s paper scenario, --init groundtruth) is one sweep item
(vio_cli.pipeline.parallel): errors_run returns its result file with, per keyframe, the position error
norm [m] and rotation error angle [deg] of the final estimate of each solver, and for iSAM2 the
real-time pose errors (eq. 57, body-frame tangent [rotation, translation]) with the 1-sigma of the
marginal at that moment.
"""

from __future__ import annotations

import io

import numpy as np

SOLVERS = ("isam2", "batch")
# the paper's system for the iSAM2-against-batch comparison: both solvers over the same graph, odometry
# without the loops that vision.rejoin_at_end closes in iSAM2's final estimate where the simulated
# landmarks come back a lap later (batch LM has no such pass)
PAPER_SYSTEM = ("vision.rejoin_at_end=false",)


def errors_run(seed: int, duration_s: float | None, optimize_overrides: tuple[str, ...]) -> bytes:
    from vio_cli.backend.config import OptimizeConfig
    from vio_cli.backend.factors import X
    from vio_cli.backend.optimize import optimize
    from vio_cli.config import load_config
    from vio_cli.data import interpolate_groundtruth
    from vio_cli.evaluation.nees import pose_errors
    from vio_cli.geometry import so3
    from vio_cli.simulation.config import SimulationConfig
    from vio_cli.simulation.dataset import simulate_dataset
    from vio_cli.studies.simulated_backend import (
        accuracy,
        problem_as_a_user_runs_it,
        problem_from_simulation,
        realtime_accuracy,
        replace_poses,
    )

    sim = load_config(SimulationConfig, None, [f"trajectory.max_duration_s={duration_s}"] if duration_s else [])
    ds = simulate_dataset(sim, seed)
    problem = problem_from_simulation(ds)
    arrays = {}
    def record(name: str, res, R, p) -> None:
        gt = interpolate_groundtruth(ds.groundtruth, res.t_ns)
        arrays[f"{name}_t_ns"] = res.t_ns
        arrays[f"{name}_position_m"] = np.linalg.norm(p - gt.p, axis=1)
        arrays[f"{name}_rotation_deg"] = np.degrees(np.linalg.norm(so3.log(np.swapaxes(gt.R, 1, 2) @ R), axis=1))
        # the trajectory's ATE after a position + yaw alignment (what `vio evaluate` reports), as a share of
        # the distance travelled: one number per run
        arrays[f"{name}_ate_percent"] = np.array(accuracy(replace_poses(res, R, p), ds)["trans_rmse_percent"])

    incremental = {}

    def at_the_last_update(i: int, isam2) -> None:
        if i == len(ds.keyframe_t_ns) - 1:  # iSAM2's own estimate, before the final passes refine it
            est = isam2.isam.calculateEstimate()
            incremental["R"] = np.array([est.atPose3(X(k)).rotation().matrix() for k in range(i + 1)])
            incremental["p"] = np.array([est.atPose3(X(k)).translation() for k in range(i + 1)])

    for solver in SOLVERS:
        cfg = load_config(OptimizeConfig, None, [*PAPER_SYSTEM, *optimize_overrides, f"solver={solver}"])
        res = optimize(problem, cfg, on_update=at_the_last_update if solver == "isam2" else None)
        record(solver, res, res.R, res.p)
        if solver == "isam2":
            gt = interpolate_groundtruth(ds.groundtruth, res.t_ns)
            record("isam2_incremental", res, incremental["R"], incremental["p"])
            record("newest", res, res.R_newest, res.p_newest)
            arrays["newest_error"] = pose_errors(res.R_newest, res.p_newest, gt.R, gt.p)
            arrays["newest_sigma"] = np.sqrt(np.maximum(np.diagonal(res.pose_cov_newest, axis1=1, axis2=2), 0.0))
            arrays["update_ms"] = res.timing_update_ms
    # as a user runs it: preintegrated at zero bias, init auto (this moving start: visual-inertial)
    cfg = load_config(OptimizeConfig, None, list(optimize_overrides))
    user = optimize(problem_as_a_user_runs_it(ds, cfg), cfg)
    arrays["user_ate_percent"] = np.array(accuracy(user, ds)["trans_rmse_percent"])
    arrays["user_realtime_ate_percent"] = np.array(realtime_accuracy(user, ds)["trans_rmse_percent"])
    arrays["user_start_keyframe"] = np.array(len(ds.keyframe_t_ns) - len(user.t_ns))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def load_errors(paths) -> dict[str, np.ndarray]:
    """The runs' arrays stacked (runs, keyframes, ...), cut to the shortest run (a per-run number
    stacks to (runs,))."""
    runs = []
    for path in paths:
        with np.load(path) as f:
            runs.append({k: f[k] for k in f.files if k != "update_ms"})
    n = min(len(r["isam2_t_ns"]) for r in runs)
    return {k: np.stack([r[k][:n] if r[k].ndim else r[k] for r in runs]) for k in runs[0]}


def rmse_over_runs(errors: np.ndarray) -> np.ndarray:
    """Per keyframe, the RMSE over the runs (axis 0) of an error (runs, keyframes)."""
    return np.sqrt(np.mean(errors**2, axis=0))


def timing_run(seed: int, duration_s: float | None, batch_every: int,
               optimize_overrides: tuple[str, ...] = ()) -> bytes:
    """Fig. 6: iSAM2's update time at every keyframe, and the time of a batch solve of the problem up to
    every batch_every-th keyframe (what a batch estimator would spend to be up to date there)."""
    import dataclasses
    import time

    from vio_cli.backend.config import OptimizeConfig
    from vio_cli.backend.optimize import optimize
    from vio_cli.config import load_config
    from vio_cli.simulation.config import SimulationConfig
    from vio_cli.simulation.dataset import simulate_dataset
    from vio_cli.studies.simulated_backend import problem_as_a_user_runs_it, problem_from_simulation

    sim = load_config(SimulationConfig, None, [f"trajectory.max_duration_s={duration_s}"] if duration_s else [])
    ds = simulate_dataset(sim, seed)
    problem = problem_from_simulation(ds)
    cfg = load_config(OptimizeConfig, None, list(optimize_overrides))
    res = optimize(problem, cfg)
    user = optimize(problem_as_a_user_runs_it(ds, cfg), cfg)  # zero-bias preintegration, init auto
    kf = problem.pre.keyframe_times_ns
    batch_cfg = load_config(OptimizeConfig, None, [*optimize_overrides, "solver=batch",
                                                   "output.smoothed_covariance=false"])
    upto, batch_s = [], []
    for n in range(batch_every, len(kf) + 1, batch_every):
        prefix = dataclasses.replace(problem, pre=problem.pre.intervals(slice(0, n - 1)),
                                     tracks=problem.tracks.select(problem.tracks.t_ns <= kf[n - 1]))
        t0 = time.perf_counter()
        optimize(prefix, batch_cfg)
        batch_s.append(time.perf_counter() - t0)
        upto.append(n)
    buf = io.BytesIO()
    np.savez(buf, isam2_keyframe=res.timing_keyframe, isam2_update_ms=res.timing_update_ms,
             batch_keyframes=np.array(upto), batch_s=np.array(batch_s), user_update_ms=user.timing_update_ms)
    return buf.getvalue()


def bias_history_run(seed: int, duration_s: float | None, every: int,
                     optimize_overrides: tuple[str, ...] = ()) -> bytes:
    """Fig. 10: the true biases at the keyframes, and after every every-th iSAM2 update the whole
    current estimate of the biases up to that keyframe (smoothing revises the past: one curve each)."""
    from vio_cli.backend.config import OptimizeConfig
    from vio_cli.backend.factors import bias_vectors
    from vio_cli.backend.optimize import optimize
    from vio_cli.config import load_config
    from vio_cli.data import interpolate_groundtruth
    from vio_cli.simulation.config import SimulationConfig
    from vio_cli.simulation.dataset import simulate_dataset
    from vio_cli.studies.simulated_backend import problem_from_simulation

    sim = load_config(SimulationConfig, None, [f"trajectory.max_duration_s={duration_s}"] if duration_s else [])
    ds = simulate_dataset(sim, seed)
    problem = problem_from_simulation(ds)
    n = len(problem.pre.keyframe_times_ns)
    updates, history = [], []

    def record(i: int, solver) -> None:
        if i % every == 0 or i == n - 1:
            b = [bias_vectors(solver.estimate(k).bias) for k in range(i + 1)]
            row = np.full((n, 6), np.nan)
            row[: i + 1] = [np.concatenate([g, a]) for g, a in b]
            updates.append(i)
            history.append(row)

    res = optimize(problem, load_config(OptimizeConfig, None, list(optimize_overrides)), on_update=record)
    gt = interpolate_groundtruth(ds.groundtruth, res.t_ns)
    buf = io.BytesIO()
    np.savez(buf, t_ns=res.t_ns, true_bias=np.hstack([gt.bg, gt.ba]),
             final_bias=np.hstack([res.bias_gyro, res.bias_acc]), updates=np.array(updates),
             history=np.array(history))
    return buf.getvalue()
