"""`--solver fixed-lag` against full iSAM2 on the paper's scenario (issue 4, Solvers).

`vio simulate`'s default scenario (120 m, 293 keyframes at 2.5 Hz, seed 0) in memory, both with the
default configuration otherwise:

* full iSAM2 (`solver isam2`): every keyframe stays in the graph;
* fixed-lag (`solver fixed-lag`, `fixed_lag.lag_s` 5 s, leaving vision factors marginalised):
  gtsam.IncrementalFixedLagSmoother keeps ~13 keyframes.

Per variant, over `--runs` runs: the per-update median of the wall time of each update (solver
update + reading the newest state; covariances timed apart), the median update, flatness = median
of the last 50 updates / median of updates 50-100, and the posyaw-aligned position RMSE
(vio_cli.studies.simulated_backend.accuracy) of the returned trajectory (fixed-lag: each keyframe's estimate
when it left the window). The machine is shared: figures move with the load.

Run: python benchmarks/bench_fixed_lag.py [--runs 3] [--lag 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from bench_optimize import flatness  # the same figures as the iSAM2 benchmark (run from the repo root)

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.optimize import optimize
from vio_cli.config import load_config
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import accuracy, problem_from_simulation

COMMAND = "python benchmarks/bench_fixed_lag.py"


def timed_runs(problem, cfg: OptimizeConfig, runs: int):
    per_run, walls, result = [], [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        result = optimize(problem, cfg)
        walls.append(time.perf_counter() - t0)
        per_run.append(result.timing_update_ms)
    return np.median(np.array(per_run), axis=0), float(np.median(walls)), result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lag", type=float, default=5.0)
    args = ap.parse_args()
    ds = simulate_dataset(SimulationConfig(), args.seed)
    problem = problem_from_simulation(ds)
    n = len(ds.keyframe_t_ns)
    fl = ["solver=fixed-lag", f"fixed_lag.lag_s={args.lag}"]
    variants = [("full iSAM2", OptimizeConfig(), args.runs),
                (f"fixed-lag {args.lag:g} s", load_config(OptimizeConfig, None, fl), args.runs)]
    print(f"paper scenario, seed {args.seed}: {n} keyframes, {len(ds.tracks)} observations; "
          f"{args.runs} runs each")
    rows = []
    for name, cfg, runs in variants:
        ms, wall, res = timed_runs(problem, cfg, runs)
        acc = accuracy(res, ds)
        rows.append((name, *flatness(ms), wall, acc, res))
    print(f"\n{'variant':34s} {'median':>9s} {'50-100':>9s} {'last 50':>9s} {'flat':>5s} {'run s':>6s} "
          f"{'pos RMSE':>9s} {'% dist':>7s} {'rot deg':>7s}")
    for name, med, early, late, ratio, wall, acc, _ in rows:
        print(f"{name:34s} {med:7.2f}ms {early:7.2f}ms {late:7.2f}ms {ratio:5.2f} {wall:6.2f} "
              f"{acc['trans_rmse_m']:8.3f}m {acc['trans_rmse_percent']:6.2f}% {acc['rot_rmse_deg']:7.2f}")
    full, fixed = rows[0], rows[1]
    print(f"\nfixed-lag / full iSAM2: median update {fixed[1] / full[1]:.2f}x, last 50 updates "
          f"{fixed[3] / full[3]:.2f}x, position RMSE {fixed[6]['trans_rmse_m'] / full[6]['trans_rmse_m']:.2f}x")
    res = fixed[7]
    w = res.stats["window_variables"]
    print(f"fixed-lag window: {int(w.max())} variables ({int(w.max()) // 3} keyframes) from update "
          f"{int(np.argmax(w == w.max()))} on; factors in the smoother at the end {int(res.timing_num_factors[-1])} "
          f"(full iSAM2: {int(full[7].timing_num_factors[-1])})")
    print("variables re-eliminated per update (median): "
          f"fixed-lag {np.median(res.stats['variables_reeliminated']):.0f} "
          f"(the marginalised keyframes must be eliminated first, so each update re-eliminates the window), "
          f"full iSAM2 {np.median(full[7].stats['variables_reeliminated']):.0f}")
    print(f"fixed-lag, outside the timed update (medians): covariances {np.median(res.stats['covariance_ms']):.2f} ms, "
          f"leaving-track bookkeeping {np.median(res.stats['prune_ms']):.2f} ms")
    print(f"\nrun: {COMMAND} --runs {args.runs} --lag {args.lag:g}")


if __name__ == "__main__":
    main()
