"""The online estimate on real motion (issue 23): every real IMU recording of ../shared/data, from its
still start and from moving starts every 10 s, as `vio preintegrate` + `vio optimize` run on folders
(vio_cli.studies.online: the streams, starts and scoring), with `init` auto and ground truth.

Streams: `vio simulate --from` euroc_v1_02 and euroc_mh_03 (5 Hz keyframes, 60 observations, survival
0.9), the same with configs/simulation_semireal.yaml, and ../shared/data/euroc_v1_02_semireal itself.
Each run covers at most 60 s from its start. Printed per run: final and real-time ATE (posyaw, % of the
path), the real-time error's maximum over the keyframes (% of the path), health-check failures (and how
many the repair mended), median / p95 of the per-keyframe update (update + health check + repair),
and how many times faster than real time the whole `vio optimize` ran. Variants side by side in the
same run (--variants): `defaults` (configs/optimize.yaml) and `before` (this round's changes that a
config can undo: QR, no health check, no relinearisation after a moved update, no speed gate on still
keyframes; the gyro-bias correction of the still test is not a config and stays).

Targets (every row): exit 0, final <= 0.3 % and real-time <= 0.5 % of the path, the real-time error
never above 1 %; median update <= 10 ms, p95 <= 50 ms, >= 10x real time.

Run: python benchmarks/bench_online.py [--quick] [--variants defaults before] [--inits auto groundtruth]
     [--streams "v1_02 sim" ...] [--starts still "moving 40 s" ...] [--repeats 3] [--workers 2]
With --repeats N every run is repeated N times, the repeats of a row spread over the benchmark (all rows
once, then again), and its times are the medians: this machine is shared, and the same run's real-time
factor moved by 1.5x between two benchmarks on it with nothing else running. The estimates are the
first repeat's (the repeats' are identical; a row whose repeats differ says so).
The streams are simulated once into benchmarks/.cache/online (git-ignored).
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from vio_cli.studies.online import DATA, STREAMS, cut, run_online, starts, stream_folder

COMMAND = "python benchmarks/bench_online.py"
CACHE = Path(__file__).resolve().parent / ".cache" / "online"
VARIANTS = {
    "defaults": (),
    "before": ("isam2.factorization=QR", "vision.linearization_mode=JACOBIAN_SVD", "health.enabled=false",
               "isam2.relinearize_when_moved=false", "no_motion.max_speed=100"),
}
TARGETS = dict(final=0.3, realtime=0.5, realtime_max=1.0, median_ms=10.0, p95_ms=50.0, realtime_factor=10.0)


def _run(args):
    folder, out_name, init, sets = args
    return run_online(Path(folder), out_name, init, sets)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the still start and one moving start per stream")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS))
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                    help="one more variant: the defaults with these --set overrides (repeatable)")
    ap.add_argument("--inits", nargs="+", default=["auto", "groundtruth"])
    ap.add_argument("--streams", nargs="+", default=[s.name for s in STREAMS])
    ap.add_argument("--starts", nargs="+", default=None, help="only these starts (e.g. still \"moving 40 s\")")
    ap.add_argument("--repeats", type=int, default=1, help="runs of each row (times: medians)")
    ap.add_argument("--workers", type=int, default=1, help="runs in parallel (timings are then noisier)")
    args = ap.parse_args()
    for spec in args.variant:
        name, _, sets = spec.partition(":")
        VARIANTS[name] = tuple(s for s in sets.split(",") if s)
        args.variants.append(name)
    unknown = set(args.variants) - set(VARIANTS)
    if unknown:
        ap.error(f"unknown variants {sorted(unknown)}: {sorted(VARIANTS)} or --variant NAME:KEY=VALUE,...")
    if not DATA.is_dir():
        print(f"skipped: {DATA} is absent (the real recordings)")
        return 0
    CACHE.mkdir(parents=True, exist_ok=True)
    jobs, rows = [], []
    for stream in STREAMS:
        if stream.name not in args.streams:
            continue
        folder = stream_folder(stream, CACHE)
        chosen = starts(folder)
        if args.quick:
            chosen = chosen[:2]
        if args.starts is not None:
            chosen = [c for c in chosen if c.label in args.starts]
        for start in chosen:
            folder_cut = cut(folder, start, CACHE, stream)
            for init in args.inits:
                for variant in args.variants:
                    rows.append((stream.name, start.label, init, variant))
                    jobs.append((str(folder_cut), f"out_{variant}_{init}", init, VARIANTS[variant]))
    with ProcessPoolExecutor(args.workers) if args.workers > 1 else _Serial() as pool:
        repeats = [list(pool.map(_run, jobs)) for _ in range(max(1, args.repeats))]
    results = [[rep[j] for rep in repeats] for j in range(len(jobs))]
    print(f"{'stream':22s} {'start':11s} {'init':11s} {'variant':9s} {'used':15s} {'final%':>7s} {'rt%':>7s} "
          f"{'rtmax%':>7s} {'health':>7s} {'med ms':>7s} {'p95 ms':>7s} {'x rt':>6s}  exit")
    misses = {k: [] for k in TARGETS}
    for (stream, start, init, variant), runs in zip(rows, results):
        r = runs[0]
        if r.exit_code:
            print(f"{stream:22s} {start:11s} {init:11s} {variant:9s} exit {r.exit_code}: {r.error[:150]}")
            if variant == "defaults":
                misses["final"].append(f"{stream}/{start}/{init}: exit {r.exit_code}")
            continue
        med = float(np.median([np.median(x.update_ms) for x in runs]))
        p95 = float(np.median([np.percentile(x.update_ms, 95) for x in runs]))
        factor = float(np.median([x.realtime_factor for x in runs]))
        same = all(x.exit_code == 0 and x.final_percent == r.final_percent and x.realtime_percent == r.realtime_percent
                   for x in runs)
        health = f"{r.health_failed}/{r.health_repaired}"
        print(f"{stream:22s} {start:11s} {init:11s} {variant:9s} {r.init:15s} {r.final_percent:7.3f} "
              f"{r.realtime_percent:7.3f} {r.realtime_max_percent:7.2f} {health:>7s} {med:7.2f} {p95:7.1f} "
              f"{factor:6.1f}  0{' (warned)' if r.warned else ''}"
              + ("" if len(runs) == 1 else f"  x rt of the {len(runs)} repeats: "
                 + ", ".join(f"{x.realtime_factor:.1f}" for x in runs) + ("" if same else "; ESTIMATES DIFFER")))
        if variant != "defaults":
            continue
        where = f"{stream}/{start}/{init}"
        for key, value, ok in (("final", r.final_percent, r.final_percent <= TARGETS["final"]),
                               ("realtime", r.realtime_percent, r.realtime_percent <= TARGETS["realtime"]),
                               ("realtime_max", r.realtime_max_percent,
                                r.realtime_max_percent <= TARGETS["realtime_max"]),
                               ("median_ms", med, med <= TARGETS["median_ms"]),
                               ("p95_ms", p95, p95 <= TARGETS["p95_ms"]),
                               ("realtime_factor", factor, factor >= TARGETS["realtime_factor"])):
            if not ok:
                misses[key].append(f"{where}: {value:.3g}")
    print("\ntargets (defaults, every row; health = failed/repaired updates):")
    for key, target in TARGETS.items():
        bad = misses[key]
        print(f"  {key:16s} {'<=' if key != 'realtime_factor' else '>='} {target:<5g} "
              f"{'met' if not bad else f'MISSED at {len(bad)}: ' + '; '.join(bad[:6])}")
    print(f"\ncommand: {COMMAND} {' '.join(sys.argv[1:])}")
    return 0


class _Serial:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    @staticmethod
    def map(fn, jobs):
        return [fn(job) for job in jobs]


if __name__ == "__main__":
    sys.exit(main())
