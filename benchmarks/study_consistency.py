"""Consistency of the back end (paper Sec. VIII-A2, Fig. 9): the average NEES of the current pose.

Monte Carlo over seeds of `vio simulate`'s paper scenario (the same landmark map, new IMU and
pixel noise per seed), --init groundtruth, iSAM2 with the default config. For every keyframe
the error of the real-time estimate (the pose right after the update that added the keyframe:
OptimizeResult.R_newest / p_newest) against the ground truth, eq. 57, normalised by the marginal
covariance at that moment (pose_cov_newest), eq. 56, averaged over the runs, eq. 58. A consistent
estimator keeps the average inside the chi-square acceptance band ([5.0, 7.0] for the 6-DoF pose
over 50 runs); above it is overconfident, below it conservative. The same for the final
smoothed estimate with its marginals (pose_cov) is printed for comparison.

Run: python benchmarks/study_consistency.py [--runs 50] [--duration 60]
(50 runs of the full 120 m take ~4 min on one core; --duration cuts each run.)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.optimize import optimize
from vio_cli.config import load_config
from vio_cli.data import interpolate_groundtruth
from vio_cli.evaluation.nees import BLOCKS, acceptance_band, average_nees, dof, nees, pose_errors
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import problem_from_simulation

COMMAND = "python benchmarks/study_consistency.py"


def run_nees(seed: int, sim: SimulationConfig, cfg: OptimizeConfig) -> tuple[dict, dict]:
    """(real-time NEES, smoothed NEES) per keyframe of one run, each {block: (N,)}."""
    ds = simulate_dataset(sim, seed)
    res = optimize(problem_from_simulation(ds), cfg)
    gt = interpolate_groundtruth(ds.groundtruth, res.t_ns)
    newest = nees(pose_errors(res.R_newest, res.p_newest, gt.R, gt.p), res.pose_cov_newest)
    smoothed = nees(pose_errors(res.R, res.p, gt.R, gt.p), res.pose_cov)
    return newest, smoothed


def report(name: str, runs: list[dict]) -> None:
    avg = average_nees(runs)
    print(f"\n{name}: average NEES over {len(runs)} runs (eq. 58), keyframes 10..end")
    print(f"{'block':10s} {'band':>14s} {'median':>8s} {'mean':>8s} {'in band':>8s} {'above':>8s} {'below':>8s}")
    for block in BLOCKS:
        lo, hi = acceptance_band(dof(block), len(runs))
        x = avg[block][10:]  # the first keyframes sit at the prior (errors ~0 by construction)
        print(f"{block:10s} [{lo:5.2f}, {hi:5.2f}] {np.median(x):8.2f} {np.mean(x):8.2f} "
              f"{np.mean((x >= lo) & (x <= hi)):8.0%} {np.mean(x > hi):8.0%} {np.mean(x < lo):8.0%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--duration", type=float, default=None, help="cut each run to this many seconds")
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="optimize config KEY=VALUE")
    args = ap.parse_args()
    sim = load_config(SimulationConfig, None,
                      [f"trajectory.max_duration_s={args.duration}"] if args.duration else [])
    cfg = load_config(OptimizeConfig, None, args.overrides)
    t0 = time.perf_counter()
    newest, smoothed = [], []
    for seed in range(args.runs):
        a, b = run_nees(seed, sim, cfg)
        newest.append(a)
        smoothed.append(b)
        print(f"seed {seed:3d}: mean pose NEES real-time {np.mean(a['pose'][10:]):6.2f}, "
              f"smoothed {np.mean(b['pose'][10:]):6.2f}", flush=True)
    report("real-time estimate (covariance.csv, trajectory_newest.tum)", newest)
    report("smoothed estimate (covariance_smoothed.csv, trajectory.tum)", smoothed)
    print(f"\n{args.runs} runs in {time.perf_counter() - t0:.0f} s")
    print(f"run: {COMMAND} --runs {args.runs}" + (f" --duration {args.duration}" if args.duration else ""))


if __name__ == "__main__":
    main()
