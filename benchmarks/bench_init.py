"""`--init visual-inertial` against `--init groundtruth` from moving starts (issue 14's targets).

For each dataset folder (made by `vio simulate`, preintegrated at its tracks' keyframes by
`vio preintegrate DIR --keyframes DIR/tracks.csv -o DIR_pre.npz`) and each start keyframe, the
problem is cut to start there (backend.problem.starting_at) and
* the visual-inertial initialiser runs (linear alignment + refinement): gravity direction error,
  scale error, velocity error at the hand-over (initialisation_errors), data used (the accepted
  window, and the wait before it), computing time;
* the back end (configs' default solver) runs from that hand-over, and from the ground truth at
  the same keyframe: ATE (posyaw alignment, RMSE over the keyframes both cover).
Targets: gravity <= 1 deg, scale <= 5 %, velocity <= 0.1 m/s, ATE <= 1.5x the ground truth's.

Run (the 30 s circle, seeds 0-2, and the real EuRoC V1_02 IMU):
  for s in 0 1 2; do vio simulate -o /tmp/bi/c$s --seed $s --duration 30;
    vio preintegrate /tmp/bi/c$s --keyframes /tmp/bi/c$s/tracks.csv -o /tmp/bi/c${s}_pre.npz; done
  vio simulate --from ../shared/data/euroc_v1_02_imu -o /tmp/bi/r   # all 40 s (no --duration with --from)
  vio preintegrate /tmp/bi/r --keyframes /tmp/bi/r/tracks.csv -o /tmp/bi/r_pre.npz
  python benchmarks/bench_init.py /tmp/bi/c0 /tmp/bi/c1 /tmp/bi/c2 /tmp/bi/r --starts 10
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.initialisation import groundtruth_state, initialisation_errors
from vio_cli.backend.optimize import optimize
from vio_cli.backend.problem import BackendProblem, keyframe_range, keyframe_times
from vio_cli.backend.vi_initial_state import visual_inertial_state
from vio_cli.data import interpolate_groundtruth
from vio_cli.evaluation.alignment import posyaw_alignment
from vio_cli.imu.noise import ImuNoise
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import InputError
from vio_cli.io.preintegrated import load_preintegrated
from vio_cli.io.tracks import read_tracks


def ate(res, gt) -> float:
    p_gt = interpolate_groundtruth(gt, res.t_ns).p
    R, t = posyaw_alignment(res.p, p_gt)
    return float(np.sqrt(np.mean(np.sum((res.p @ R.T + t - p_gt) ** 2, axis=1))))


def one_start(folder: str, start: int, cfg: OptimizeConfig) -> dict:
    ds = open_dataset(folder)
    pre, trk = keyframe_range(load_preintegrated(f"{folder}_pre.npz"), read_tracks(f"{folder}/tracks.csv"), start)
    camera, gt = ds.camera_sensor(), ds.groundtruth()
    noise = ImuNoise.from_array(pre.noise)
    row = {"dataset": folder, "start": start}
    t0 = time.perf_counter()
    try:
        init = visual_inertial_state(pre, trk, camera, cfg, f"{folder}/tracks.csv")
    except InputError as exc:
        row["refused"] = exc.problem
        return row
    row["init_s"] = time.perf_counter() - t0
    row.update(initialisation_errors(init, gt, camera.T_BS))
    d = init.details
    row["data_s"], row["waited_s"] = d["data_s"], d["waited_s"]
    pre_v, trk_v = keyframe_range(pre, trk, init.start_keyframe)
    res_vi = optimize(BackendProblem(pre_v, trk_v, camera, noise, init), cfg)
    gt_init = groundtruth_state(gt, int(keyframe_times(pre_v)[0]))
    res_gt = optimize(BackendProblem(pre_v, trk_v, camera, noise, gt_init), cfg)
    row["ate_vi"], row["ate_gt"] = ate(res_vi, gt), ate(res_gt, gt)
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folders", nargs="+")
    ap.add_argument("--starts", type=int, default=10, help="start keyframes per dataset, spread over its first half")
    args = ap.parse_args()
    cfg = OptimizeConfig()
    cfg = replace(cfg, init="visual-inertial")
    rows = []
    print(f"{'dataset':>14} {'start':>5} {'grav deg':>8} {'scale %':>8} {'vel m/s':>8} {'data s':>6} {'wait s':>6} "
          f"{'init s':>6} {'ATE vi':>7} {'ATE gt':>7} {'ratio':>6}")
    for folder in args.folders:
        n = len(keyframe_times(load_preintegrated(f"{folder}_pre.npz")))
        for start in np.linspace(0, n // 2, args.starts).astype(int):
            r = one_start(folder, int(start), cfg)
            rows.append(r)
            if "refused" in r:
                print(f"{folder[-14:]:>14} {start:5d} refused: {r['refused']}")
                continue
            print(f"{folder[-14:]:>14} {start:5d} {r['gravity_direction_error_deg']:8.2f} "
                  f"{r.get('scale_error_percent', np.nan):8.1f} {r['velocity_error_m_s']:8.3f} {r['data_s']:6.1f} "
                  f"{r['waited_s']:6.1f} {r['init_s']:6.1f} {r['ate_vi']:7.3f} {r['ate_gt']:7.3f} "
                  f"{r['ate_vi'] / r['ate_gt']:6.2f}", flush=True)
    ok = [r for r in rows if "refused" not in r]
    if ok:
        med = {k: float(np.median([abs(r[k]) for r in ok])) for k in
               ("gravity_direction_error_deg", "scale_error_percent", "velocity_error_m_s", "init_s")}
        ratio = float(np.median([r["ate_vi"] / r["ate_gt"] for r in ok]))
        met = sum(abs(r["gravity_direction_error_deg"]) <= 1 and abs(r["scale_error_percent"]) <= 5
                  and r["velocity_error_m_s"] <= 0.1 and r["ate_vi"] <= 1.5 * r["ate_gt"] for r in ok)
        print(f"medians over {len(ok)} starts ({len(rows) - len(ok)} refused): gravity "
              f"{med['gravity_direction_error_deg']:.2f} deg, |scale| {med['scale_error_percent']:.1f} %, "
              f"velocity {med['velocity_error_m_s']:.3f} m/s, init "
              f"{med['init_s']:.1f} s, ATE ratio {ratio:.2f}; all targets met at {met} of {len(ok)}")


if __name__ == "__main__":
    main()
