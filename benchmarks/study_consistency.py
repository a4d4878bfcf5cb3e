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
import io
import time

import numpy as np

from vio_cli.evaluation.nees import BLOCKS
from vio_cli.studies.consistency import SKIP_KEYFRAMES, nees_run, summarise

COMMAND = "python benchmarks/study_consistency.py"


def run_nees(seed: int, duration: float | None, overrides: tuple[str, ...]) -> tuple[dict, dict]:
    """(real-time NEES, smoothed NEES) per keyframe of one run, each {block: (N,)}: the run of
    `vio paper fig9` (vio_cli.studies.consistency.nees_run), with any optimize config."""
    with np.load(io.BytesIO(nees_run(seed, duration, overrides))) as f:
        return ({b: f[f"newest_{b}"] for b in BLOCKS}, {b: f[f"smoothed_{b}"] for b in BLOCKS})


def report(name: str, runs: list[dict]) -> None:
    n = min(len(r["pose"]) for r in runs)
    stats = summarise([{b: r[b][:n] for b in BLOCKS} for r in runs])
    print(f"\n{name}: average NEES over {len(runs)} runs (eq. 58), keyframes {SKIP_KEYFRAMES}..end")
    print(f"{'block':10s} {'band':>14s} {'median':>8s} {'mean':>8s} {'in band':>8s} {'above':>8s} {'below':>8s}")
    for block in BLOCKS:
        st = stats[block]
        lo, hi = st["band"]
        print(f"{block:10s} [{lo:5.2f}, {hi:5.2f}] {st['median']:8.2f} {st['mean']:8.2f} "
              f"{st['in_band']:8.0%} {st['above']:8.0%} {st['below']:8.0%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--duration", type=float, default=None, help="cut each run to this many seconds")
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="optimize config KEY=VALUE")
    args = ap.parse_args()
    t0 = time.perf_counter()
    newest, smoothed = [], []
    for seed in range(args.runs):
        a, b = run_nees(seed, args.duration, tuple(args.overrides))
        newest.append(a)
        smoothed.append(b)
        print(f"seed {seed:3d}: mean pose NEES real-time {np.mean(a['pose'][SKIP_KEYFRAMES:]):6.2f}, "
              f"smoothed {np.mean(b['pose'][SKIP_KEYFRAMES:]):6.2f}", flush=True)
    report("real-time estimate (covariance.csv, trajectory_newest.tum)", newest)
    report("smoothed estimate (covariance_smoothed.csv, trajectory.tum)", smoothed)
    print(f"\n{args.runs} runs in {time.perf_counter() - t0:.0f} s (in parallel: vio paper fig9 --runs N)")
    print(f"run: {COMMAND} --runs {args.runs}" + (f" --duration {args.duration}" if args.duration else ""))


if __name__ == "__main__":
    main()
