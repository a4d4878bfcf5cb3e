"""Speed of the back end on the paper's scenario (issue 4, item 4; paper Fig. 6).

`vio simulate`'s default scenario (circle of 3 m radius, 120 m, 293 keyframes at 2.5 Hz,
50 observations per keyframe, seed 0), run in memory through vio_cli.backend:

* iSAM2 with our CustomFactor (the default configuration): wall time of every update
  (isam.update + reading the newest state for the next prediction), 3 runs, per-update medians;
  targets: median <= 10 ms (the paper's figure on an i7 laptop), and flat: median of the last
  50 updates <= 1.5x the median of updates 50-100;
* references in the same process: iSAM2 with GTSAM's native ImuFactor; iSAM2 with smart factors
  grown in place and announced by ISAM2UpdateParams.newAffectedKeys (vision.growth = affected-keys)
  instead of remove + re-add (the default, replace);
  iSAM2 checking relinearisation at every update (relinearize_skip = 1); iSAM2 checking only the
  top of the Bayes tree for relinearisation (partial_relinearization_check = true);
  and configs/optimize_local_map.yaml (landmarks seen again within 50 keyframes rejoin their
  factor), against the same targets;
* batch Levenberg-Marquardt over the whole graph, re-solved at every keyframe (warm-started):
  its time grows with the trajectory.

Writes benchmarks/out/bench_optimize.png (update time per keyframe, iSAM2 vs batch, and the
histogram of iSAM2 update times, as Fig. 6). The machine is shared: figures move with the load.

Run: python benchmarks/bench_optimize.py [--runs 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.optimize import optimize
from vio_cli.config import load_config
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import accuracy, problem_from_simulation

COMMAND = "python benchmarks/bench_optimize.py"
OUT = Path(__file__).resolve().parent / "out" / "bench_optimize.png"
LOCAL_MAP = Path(__file__).resolve().parents[1] / "configs" / "optimize_local_map.yaml"


def isam2_times(problem, cfg: OptimizeConfig, runs: int):
    per_run, result = [], None
    for _ in range(runs):
        result = optimize(problem, cfg)
        per_run.append(result.timing_update_ms)
    return np.median(np.array(per_run), axis=0), result


def flatness(ms: np.ndarray) -> tuple[float, float, float, float]:
    early, late = float(np.median(ms[50:100])), float(np.median(ms[-50:]))
    return float(np.median(ms)), early, late, late / early


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    ds = simulate_dataset(SimulationConfig(), args.seed)
    problem = problem_from_simulation(ds)
    n = len(ds.keyframe_t_ns)
    print(f"paper scenario, seed {args.seed}: {n} keyframes, {len(ds.tracks)} observations; {args.runs} runs each")
    variants = {
        "iSAM2, our CustomFactor (default)": OptimizeConfig(),
        "iSAM2, GTSAM ImuFactor": OptimizeConfig(imu_factor="gtsam"),
        "iSAM2, smart factors newAffectedKeys": load_config(OptimizeConfig, None, ["vision.growth=affected-keys"]),
        "iSAM2, relinearize_skip=1": load_config(OptimizeConfig, None, ["isam2.relinearize_skip=1"]),
        "iSAM2, partial relinearisation check": load_config(OptimizeConfig, None,
                                                            ["isam2.partial_relinearization_check=true"]),
        "iSAM2, local map (optimize_local_map)": load_config(OptimizeConfig, LOCAL_MAP),
    }
    rows, curves, relin_mask = [], {}, {}
    for name, cfg in variants.items():
        t0 = time.perf_counter()
        ms, res = isam2_times(problem, cfg, args.runs)
        wall = (time.perf_counter() - t0) / args.runs
        med, early, late, ratio = flatness(ms)
        acc = accuracy(res, ds)
        rows.append((name, med, early, late, ratio, wall, acc["trans_rmse_m"]))
        curves[name] = ms
        relin_mask[name] = res.stats["variables_relinearized"] > 0
    t0 = time.perf_counter()
    batch = optimize(problem, OptimizeConfig(solver="batch"))
    batch_wall = time.perf_counter() - t0
    b_acc = accuracy(batch, ds)

    print(f"\n{'variant':38s} {'median':>8s} {'50-100':>8s} {'last 50':>8s} {'ratio':>6s} {'run s':>7s} {'ATE m':>7s}")
    for name, med, early, late, ratio, wall, e in rows:
        print(f"{name:38s} {med:7.2f}ms {early:7.2f}ms {late:7.2f}ms {ratio:6.2f} {wall:7.2f} {e:7.4f}")
    default = rows[0]
    print(f"\ntarget: median iSAM2 update <= 10 ms (paper, i7 laptop): measured {default[1]:.2f} ms "
          f"-> ratio to target {default[1] / 10.0:.2f} ({'PASS' if default[1] <= 10 else 'FAIL'})")
    print(f"target: flat, last 50 / updates 50-100 <= 1.5: measured {default[4]:.2f} "
          f"({'PASS' if default[4] <= 1.5 else 'FAIL'})")
    lm = rows[5]
    print(f"local map (ATE {lm[6]:.4f} m): median {lm[1]:.2f} ms ({'PASS' if lm[1] <= 10 else 'FAIL'}), "
          f"flat {lm[4]:.2f} ({'PASS' if lm[4] <= 1.5 else 'FAIL'})")
    for name in ("iSAM2, our CustomFactor (default)", "iSAM2, partial relinearisation check"):
        ms0, mask = curves[name], relin_mask[name]
        idx = np.arange(len(ms0))
        early_r = ms0[mask & (idx >= 50) & (idx < 100)]
        late_r = ms0[mask & (idx >= len(ms0) - 50)]
        print(f"{name}: mean {ms0.mean():.2f} ms, p95 {np.percentile(ms0, 95):.2f} ms, max {ms0.max():.1f} ms; "
              f"{int(mask.sum())} updates relinearised (every relinearize_skip-th checks): median "
              f"{np.median(early_r):.1f} ms in updates 50-100, {np.median(late_r):.1f} ms in the last 50")
    print(f"reference GTSAM ImuFactor / ours median: {rows[1][1] / default[1]:.2f}; "
          f"newAffectedKeys / replace: {rows[2][1] / default[1]:.2f}; skip 1 / skip 10: {rows[3][1] / default[1]:.2f}")
    bk, bms = batch.timing_keyframe, batch.timing_update_ms
    print(f"\nbatch LM (re-solved at every keyframe, warm start): total {batch_wall:.1f} s, "
          f"ATE {b_acc['trans_rmse_m']:.4f} m "
          f"(iSAM2 {default[6]:.4f} m, ratio {default[6] / b_acc['trans_rmse_m']:.3f})")
    shown = list(zip(bk, bms))[::25]
    if shown[-1][0] != bk[-1]:
        shown.append((bk[-1], bms[-1]))
    for k, ms in shown:
        print(f"  keyframe {int(k):4d}: {ms:8.1f} ms")
    grow = np.median(bms[-50:]) / np.median(bms[50:100])
    print(f"batch time, median of the last 50 solves / solves 50-100: {grow:.1f}x (grows with the trajectory)")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, hx) = plt.subplots(1, 2, figsize=(11, 4))
    ax.semilogy(np.arange(n), curves["iSAM2, our CustomFactor (default)"], ".", ms=3, label="iSAM2 (ours)")
    ax.semilogy(np.arange(n), curves["iSAM2, GTSAM ImuFactor"], ".", ms=3, alpha=0.6, label="iSAM2 (GTSAM ImuFactor)")
    ax.semilogy(bk, bms, "o-", ms=3, label="batch LM (whole graph)")
    ax.set_xlabel("keyframe")
    ax.set_ylabel("time per solve [ms]")
    ax.legend()
    ax.set_title("CPU time for inference (cf. paper Fig. 6)")
    hx.hist(curves["iSAM2, our CustomFactor (default)"], bins=40)
    hx.set_xlabel("iSAM2 update [ms]")
    hx.set_ylabel("updates")
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(f"\nwrote {OUT}\nrun: {COMMAND}")


if __name__ == "__main__":
    main()
