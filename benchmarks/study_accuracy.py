"""Accuracy of the back end (issue 4, items 2 and 3): the paper's scenario over seeds, and a real
IMU (EuRoC V1_02 through `vio simulate --from`'s library API).

Paper scenario (`vio simulate` defaults: circle of 3 m radius, 120 m, 2.5 Hz keyframes, 50
observations per keyframe, 1 px noise), --init groundtruth, per seed: posyaw-aligned ATE
(vio_cli.evaluation), rotation RMSE, final gyro / accel bias errors, for iSAM2 (default config)
and batch LM; target: position RMSE <= 0.1 % of the distance, iSAM2 within 10 % of batch.

The simulator's tracker keeps a landmark while it stays in view and fills free slots with the
newly visible landmarks farthest from the tracked ones (camera.new_feature_selection = spread);
--random-features fills them uniformly instead (shorter tracks: the "naive track handling" of the
issue's prototype). Its feature ids are landmark ids, so a landmark seen again a lap later could
continue "its track": by default (vision.max_track_gap = 5) such a re-observation starts a new
factor (odometry, constant-time updates); --local-map uses configs/optimize_local_map.yaml
(one factor per landmark over its last 50 keyframes: each lap tied to the previous one), with
JACOBIAN_SVD + QR for the real IMU (--real).

Run: python benchmarks/study_accuracy.py [--seeds 0 1 2 3 4] [--no-batch] [--local-map] [--random-features]
     python benchmarks/study_accuracy.py --real ../shared/data/euroc_v1_02_imu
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
from vio_cli.simulation.dataset import simulate_dataset, simulate_from_recording
from vio_cli.studies.simulated_backend import accuracy, problem_from_simulation

COMMAND = "python benchmarks/study_accuracy.py"
LOCAL_MAP = Path(__file__).resolve().parents[1] / "configs" / "optimize_local_map.yaml"
REAL_IMU = ["vision.linearization_mode=JACOBIAN_SVD", "isam2.factorization=QR"]  # CHOLESKY fails on EuRoC's IMU


def row(label: str, a: dict, seconds: float) -> str:
    return (f"{label:28s} {a['trans_rmse_m']:8.4f} {a['trans_rmse_percent']:7.3f} {a['rot_rmse_deg']:8.3f} "
            f"{a['bias_gyro_error']:10.2e} {a['bias_acc_error']:10.2e} {seconds:7.1f}")


HEADER = (f"{'run':28s} {'ATE m':>8s} {'% dist':>7s} {'rot deg':>8s} {'|dbg| r/s':>10s} {'|dba| m/s2':>10s} "
          f"{'time s':>7s}")


def run(problem, ds, cfg):
    t0 = time.perf_counter()
    res = optimize(problem, cfg)
    return res, accuracy(res, ds), time.perf_counter() - t0


def paper_scenario(seeds, batch: bool, local_map: bool, random_features: bool) -> None:
    path = LOCAL_MAP if local_map else None
    sets = []
    cfg = load_config(OptimizeConfig, path, sets)
    sim = load_config(SimulationConfig, None, ["camera.new_feature_selection=random"] if random_features else [])
    print(f"paper scenario (new features: {sim.camera.new_feature_selection}), --init groundtruth, "
          f"config {path.name if path else 'defaults'}{' + ' + ' '.join(sets) if sets else ''}")
    print(HEADER + f" {'median ms':>9s} {'ms 50-100':>9s} {'ms last50':>9s}")
    isam, bat = [], []
    for seed in seeds:
        ds = simulate_dataset(sim, seed)
        problem = problem_from_simulation(ds)
        res, a, sec = run(problem, ds, cfg)
        isam.append(a)
        ms = res.timing_update_ms
        print(row(f"seed {seed} iSAM2", a, sec) + f" {np.median(ms):9.2f} {np.median(ms[50:100]):9.2f} "
              f"{np.median(ms[-50:]):9.2f}", flush=True)
        if batch:
            _, b, sec = run(problem, ds, load_config(OptimizeConfig, path, sets + ["solver=batch"]))
            bat.append(b)
            print(row(f"seed {seed} batch LM", b, sec), flush=True)
    mean = lambda rows, k: float(np.mean([r[k] for r in rows]))  # noqa: E731
    print(f"\nmean iSAM2: ATE {mean(isam, 'trans_rmse_m'):.4f} m = {mean(isam, 'trans_rmse_percent'):.3f} % of "
          f"{mean(isam, 'distance_m'):.0f} m "
          f"(target <= 0.1 %: {'PASS' if mean(isam, 'trans_rmse_percent') <= 0.1 else 'FAIL'}), "
          f"rot {mean(isam, 'rot_rmse_deg'):.3f} deg, |dbg| {mean(isam, 'bias_gyro_error'):.2e}, "
          f"|dba| {mean(isam, 'bias_acc_error'):.2e}")
    if bat:
        ratio = mean(isam, "trans_rmse_m") / mean(bat, "trans_rmse_m")
        print(f"mean batch: ATE {mean(bat, 'trans_rmse_m'):.4f} m; iSAM2 / batch = {ratio:.3f} "
              f"(target <= 1.10: {'PASS' if ratio <= 1.10 else 'FAIL'})")


def real_imu(dataset: str) -> None:
    print(f"real IMU and ground truth of {dataset}, synthetic landmarks and tracks (vio simulate --from), "
          f"--init groundtruth")
    ds = simulate_from_recording(dataset, SimulationConfig(), 0)
    problem = problem_from_simulation(ds)
    print(HEADER)
    for label, path, sets in (("iSAM2 defaults (odometry)", None, []), ("batch LM defaults", None, ["solver=batch"]),
                              ("iSAM2 local map", LOCAL_MAP, REAL_IMU),
                              ("batch LM local map", LOCAL_MAP, REAL_IMU + ["solver=batch"])):
        res, a, sec = run(problem, ds, load_config(OptimizeConfig, path, sets))
        print(row(label, a, sec), flush=True)
        gt = ds.groundtruth
        j = np.searchsorted(gt.t_ns, res.t_ns)
        for k in (0, len(j) // 2, len(j) - 1):
            print(f"    keyframe {k:3d}: bg {np.round(res.bias_gyro[k], 4)} (GT {np.round(gt.bg[j[k]], 4)})  "
                  f"ba {np.round(res.bias_acc[k], 3)} (GT {np.round(gt.ba[j[k]], 3)})")
    print("target: ATE RMSE < 0.05 m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--no-batch", action="store_true")
    ap.add_argument("--local-map", action="store_true", help="configs/optimize_local_map.yaml")
    ap.add_argument("--random-features", action="store_true", help="camera.new_feature_selection = random")
    ap.add_argument("--real", metavar="DATASET", help="EuRoC folder with imu0 and ground truth (item 3)")
    args = ap.parse_args()
    if args.real:
        real_imu(args.real)
    else:
        paper_scenario(args.seeds, not args.no_batch, args.local_map, args.random_features)
    print(f"run: {COMMAND}")


if __name__ == "__main__":
    main()
