"""vio-cli's back end against the pipeline a user would write with GTSAM alone (issue 28), side by side in
one run on the same data: ../shared/tools/gtsam_plain_vio.py (CombinedImuFactor, one
SmartProjectionPoseFactorCal3_S2 per track re-added as it grows, default ISAM2Params, priors from the
ground truth at the first keyframe; reference only, run from where it lies) and `vio optimize`
(init groundtruth, the same start, asked for the reference's outputs: no covariance_smoothed.csv; and its
default start, init auto, with the defaults).

Streams: those of benchmarks/bench_online.py (vio_cli.studies.online: real EuRoC IMU and motion,
synthetic tracks, still and moving starts, at most 60 s each) and the paper's scenario
(`vio simulate`, 2.5 Hz keyframes, 50 observations, seed 0, the whole 120 m circle). On every simulated
stream a landmark seen again keeps its id (a simulator's data association; a real front end gives it a new
one), and the reference ties the views through its one factor per id. The paper's circle is the scenario
vio-cli's preset for such data was made for, configs/optimize_local_map.yaml (a landmark seen again
within 50 keyframes rejoins its factor; a lap is 50 keyframes): there vio-cli runs with it, both starts,
the defaults' figures printed beside (with them every return starts a new track and no lap is tied to
the next online; its final estimate closes them at the end, vision.rejoin_at_end). The streams of real
motion run vio-cli's defaults, what a user of a real front end runs (the preset, with QR as a real IMU
needs, costs 8-21x the time there; docs/results.md): their online estimate splits a returning landmark's
track at gaps (vision.max_track_gap), their final estimate rejoins it (vision.rejoin_at_end).

Printed per stream: the reference's update time (median, p95, sum), its whole run (reading, graph
building, updates, its estimate after each, writing; the interpreter's start and imports apart) and its
final and online ATE (posyaw, % of the path) or its failure; vio-cli's the same: its per-keyframe latency
(update + health check + repair), its real-time marginals' time (work the reference does not do:
covariance.csv) and its whole optimize call (reading, initialisation, updates, health checks, final
passes, writing). Ratios: vio-cli's updates / the reference's updates, and vio-cli's optimize without the
marginals / the reference's whole run. Targets (every stream the reference finishes): the latter <= 1.0x,
final and online ATE <= the reference's; where the reference fails, vio-cli within bench_online's bounds.
Last, per stream, the share of the IMU time the reference leaves out (it integrates from the first IMU
sample at or after each keyframe).

Times are medians over --repeats runs of each side, the two interleaved (the accuracies are deterministic).

--front-end-ids gives both sides the tracks a real front end would write: the simulated streams give a
landmark seen again after a gap its old id (free loop closures, which the reference takes all along and
vio-cli in its final estimate), a front end that lost it a new one (vio_cli.studies.online.with_front_end_ids).
--reference runs another script of the reference's interface (DATASET OUT.tum, its printed line), e.g. a
corrected copy kept outside the project: the reference integrates each interval from the first IMU sample at
or after the keyframe, dropping the time before it (3.15 ms of each interval on every simulated stream here,
whose keyframes lie 1.85 ms after an IMU sample; docs/results.md measures what that does).

Run: python benchmarks/bench_vs_gtsam.py [--quick] [--repeats N] [--streams ...] [--front-end-ids]
     [--reference FILE]
(skips, saying why, where ../shared/tools or ../shared/data is absent)
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.io.dataset import open_dataset
from vio_cli.io.tracks import read_tracks
from vio_cli.io.tum import read_tum
from vio_cli.studies.online import (
    DATA,
    REPO,
    STREAMS,
    ate_percent,
    cut,
    run_online,
    starts,
    stream_folder,
    with_front_end_ids,
)

COMMAND = "python benchmarks/bench_vs_gtsam.py"
REFERENCE = REPO.parent / "shared" / "tools" / "gtsam_plain_vio.py"
CACHE = Path(__file__).resolve().parent / ".cache" / "online"
LOCAL_MAP = REPO / "configs" / "optimize_local_map.yaml"  # the preset for landmarks that come back
PRINTED = re.compile(r"update median ([\d.]+) ms p95 ([\d.]+) ms, total ([\d.]+) s")


def paper_scenario() -> Path:
    """The paper's scenario as a dataset folder (vio simulate -o X --seed 0), made once."""
    from vio_cli.simulation.config import SimulationConfig
    from vio_cli.simulation.dataset import simulate_dataset, write_dataset

    folder = CACHE / "paper_circle"
    if not (folder / "tracks.csv").is_file():
        write_dataset(simulate_dataset(SimulationConfig(), 0), folder)
    return folder


def reference_dropped_share(folder: Path) -> float:
    """The share of the IMU time the reference leaves out: it integrates each interval from the first IMU
    sample at or after the keyframe (`t_imu >= ti`), so the stretch from a keyframe between samples to the
    next sample is never integrated (0 where the keyframes are IMU sample times, as EuRoC's camera is)."""
    t_kf = np.unique(read_tracks(folder / "tracks.csv").t_ns)
    t_imu = open_dataset(folder).imu().t_ns
    first = np.minimum(np.searchsorted(t_imu, t_kf[:-1], side="left"), len(t_imu) - 1)
    dropped = np.clip(np.minimum(t_imu[first], t_kf[1:]) - t_kf[:-1], 0, None)
    return float(dropped.sum() / (t_kf[-1] - t_kf[0]))


def import_seconds() -> float:
    """The interpreter's start and the reference's imports (gtsam, numpy, yaml): not part of its work."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import gtsam, numpy, yaml"], check=True)
    return time.perf_counter() - t0


def run_reference(folder: Path, reference: Path = REFERENCE) -> dict:
    out = folder / "plain.tum"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(reference), str(folder), str(out)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    m = PRINTED.search(proc.stdout)
    if proc.returncode != 0 or m is None:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"failed": f"exit {proc.returncode}: {last[:90]}", "wall_s": wall}
    gt = open_dataset(folder).groundtruth()
    final, newest = read_tum(out), read_tum(folder / "plain_newest.tum")
    from vio_cli.data import interpolate_groundtruth

    p_gt = interpolate_groundtruth(gt, np.round(final.t_s * 1e9).astype(np.int64)).p
    path = float(np.sum(np.linalg.norm(np.diff(p_gt, axis=0), axis=1)))
    f, _ = ate_percent(final.t_s, final.p, gt, path)
    n, nmax = ate_percent(newest.t_s, newest.p, gt, path)
    return {"median_ms": float(m.group(1)), "p95_ms": float(m.group(2)), "updates_s": float(m.group(3)),
            "final": f, "online": n, "online_max": nmax, "wall_s": wall - import_seconds()}


def median_reference(runs: list[dict]) -> dict:
    """The first run's figures with the median of each time (a failure in any run is the result)."""
    failed = [r for r in runs if "failed" in r]
    if failed:
        return failed[0]
    times = ("median_ms", "p95_ms", "updates_s", "wall_s")
    return {**runs[0], **{k: float(np.median([r[k] for r in runs])) for k in times}}


def median_vio(runs: list):
    """The run of median optimize time, with the median marginals' time (exit codes: the first failure)."""
    failed = [r for r in runs if r.exit_code]
    if failed:
        return failed[0]
    mid = sorted(runs, key=lambda r: r.optimize_s)[len(runs) // 2]
    return dataclasses.replace(mid, marginals_s=float(np.median([r.marginals_s for r in runs])))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the still start and one moving start per stream")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each side per stream (times: medians)")
    ap.add_argument("--streams", nargs="+", default=[s.name for s in STREAMS] + ["paper circle"])
    ap.add_argument("--front-end-ids", action="store_true",
                    help="renumber the tracks (both sides) as a real front end's: a new id after a gap of more "
                         "than vision.max_track_gap keyframes; the circle then runs vio-cli's defaults")
    ap.add_argument("--reference", type=Path, default=REFERENCE, help="the reference's script (DATASET OUT.tum)")
    args = ap.parse_args()
    if args.reference != REFERENCE and not args.reference.is_file():
        print(f"error: --reference {args.reference}: no such file", file=sys.stderr)
        return 2
    for needed, what in ((args.reference, "the reference pipeline"), (DATA, "the real recordings")):
        if not needed.exists():
            print(f"skipped: {needed} ({what}) is absent")
            return 0
    CACHE.mkdir(parents=True, exist_ok=True)
    cases = []
    if "paper circle" in args.streams:
        cases.append(("paper circle", "whole", paper_scenario(), LOCAL_MAP))
    for stream in STREAMS:
        if stream.name in args.streams:
            folder = stream_folder(stream, CACHE)
            chosen = starts(folder)[:2] if args.quick else starts(folder)
            cases += [(stream.name, s.label, cut(folder, s, CACHE, stream), None) for s in chosen]
    if args.front_end_ids:
        gap = OptimizeConfig().vision.max_track_gap
        cases = [(name, label, with_front_end_ids(folder, gap), None) for name, label, folder, _ in cases]
    print(f"{'stream':22s} {'start':11s} | {'reference: med/p95 ms':>21s} {'upd s':>6s} {'final%':>7s} {'online%':>8s}"
          f" | {'vio (gt): med/p95 ms':>20s} {'upd s':>6s} {'marg s':>6s} {'opt s':>6s} {'final%':>7s} {'online%':>8s}"
          f" | {'vio (auto): final%':>18s} {'online%':>8s} | {'upd/ref':>7s} {'opt-marg/ref run':>16s}")
    misses = []
    notes, dropped = [], []
    for name, label, folder, config in cases:
        dropped.append(f"{name} {label}: {100 * reference_dropped_share(folder):.2f} %")
        refs, runs = [], []
        for _ in range(max(args.repeats, 1)):  # interleaved: a change of load hits both sides alike
            refs.append(run_reference(folder, args.reference))
            # the outputs the reference gives (trajectories): no covariance_smoothed.csv (its final marginals)
            runs.append(run_online(folder, "out_gt", "groundtruth", ("output.smoothed_covariance=false",), config))
        ref, ours = median_reference(refs), median_vio(runs)
        auto = run_online(folder, "out_defaults_auto", "auto", (), config)
        if config is not None:
            plain = run_online(folder, "out_defaults_gt", "groundtruth", ("output.smoothed_covariance=false",))
            with_defaults = (f"final {plain.final_percent:.3f} %, online {plain.realtime_percent:.3f} %, optimize "
                             f"{plain.optimize_s:.1f} s" if not plain.exit_code else
                             f"exit {plain.exit_code}: {plain.error[:60]}")
            notes.append(f"{name}: vio-cli with {config.relative_to(REPO)} (both starts); with the defaults "
                         f"(ground-truth start) {with_defaults}")
        row = f"{name:22s} {label:11s} | "
        if "failed" in ref:
            row += f"{ref['failed'][:44]:44s}"
        else:
            row += (f"{ref['median_ms']:9.2f}/{ref['p95_ms']:<5.1f} run {ref['wall_s']:5.2f} {ref['updates_s']:6.2f} "
                    f"{ref['final']:7.3f} {ref['online']:8.3f}")
        if ours.exit_code:
            row += f" | vio exit {ours.exit_code}: {ours.error[:60]}"
            print(row)
            misses.append(f"{name}/{label}: vio exit {ours.exit_code}")
            continue
        # GraphBuilder + iSAM2 update (+ relinearising update) alone, as the reference's "total" counts
        upd_s = float(np.sum(ours.update_ms)) / 1e3
        marg_s = ours.marginals_s
        row += (f" | {np.median(ours.update_ms):9.2f}/{np.percentile(ours.update_ms, 95):<10.1f} {upd_s:6.2f} "
                f"{marg_s:6.2f} {ours.optimize_s:6.2f} {ours.final_percent:7.3f} {ours.realtime_percent:8.3f}")
        row += (f" | {auto.final_percent:18.3f} {auto.realtime_percent:8.3f}" if not auto.exit_code else
                f" | {'exit ' + str(auto.exit_code):>27s}")
        if "failed" not in ref:
            r_upd, r_opt = upd_s / ref["updates_s"], (ours.optimize_s - marg_s) / ref["wall_s"]
            row += f" | {r_upd:7.2f} {r_opt:16.2f}"
            for what, mine, theirs in (("time", r_opt, 1.0), ("final", ours.final_percent, ref["final"]),
                                       ("online", ours.realtime_percent, ref["online"])):
                if mine > theirs:
                    misses.append(f"{name}/{label}: {what} {mine:.3g} > {theirs:.3g}")
        elif ours.final_percent > 0.3 or ours.realtime_percent > 0.5:
            misses.append(f"{name}/{label}: reference failed; vio {ours.final_percent:.3f} / "
                          f"{ours.realtime_percent:.3f}")
        print(row, flush=True)
    for note in notes:
        print(note)
    print("IMU time the reference does not integrate (each keyframe to the next IMU sample): " + "; ".join(dropped))
    print("\ntargets (time <= 1.0x, final and online ATE <= the reference's; where it fails, bench_online's bounds): "
          + ("met" if not misses else f"MISSED at {len(misses)}: " + "; ".join(misses)))
    print(f"\ncommand: {COMMAND} {shlex.join(sys.argv[1:])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
