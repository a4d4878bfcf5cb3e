"""The whole pipeline on imagery shaped like a real recording (issue 24): `vio run` with the defaults (the real
front end, `init: auto`) beside `vio run --tracks` (the simulator's ideal tracks) on photo-real renders along
the real motion and real IMU of EuRoC recordings.

    python benchmarks/bench_end_to_end.py [--seconds 40] [--sequences v1_02,mh_03] [--variants base,light,fisheye]
                                          [--repeats 1] [--rebuild] [--set KEY=VALUE ...] [--keep DIR]
    python benchmarks/bench_end_to_end.py --seconds 20 --sequences v1_02 --variants base     # quick
    python benchmarks/bench_end_to_end.py --variants base --set keyframes.max_time_gap_s=0.3  # a front-end key

(--set: configs/frontend.yaml with that key changed, for the defaults' runs; --render-only builds the cache;
--cache DIR another cache folder, e.g. for an older checkout's copy of this file; --keep DIR keeps the outputs.)

Renders (`vio simulate --from RECORDING --render`, vio_cli.simulation): 752x480 at 20 Hz with EuRoC cam0's
intrinsics and radial-tangential distortion, photographic textures, 5 ms motion blur (8 sub-frames), shot and
read noise (2 and 1.5 grey levels), the recording's real IMU and ground truth, --seconds of it:
- v1_02: ../shared/data/euroc_v1_02 from its start (a 4 s still start, then flight in the Vicon room);
- mh_03: ../shared/data/euroc_mh_03 from 7.5 s (after the hand-held start: 8.5 s standing on the floor,
  take-off, the machine hall);
variants: base (the above), light (+ vignetting 0.5 and exposure changes exp(0.3 sin(2 pi t / 4 s))),
fisheye (equidistant, f = 300 px, no distortion: 72 deg off the axis at the image's sides). The ideal tracks
(the dataset's tracks.csv): 5 Hz keyframes, up to 60 observations, 1 px noise, a track lives while in view.
Renders are cached in benchmarks/renders/ (git-ignored), rebuilt when missing or made with another config.

Each run is `vio run DATASET -o OUT` (configs/pipeline.yaml, as the CLI calls it: run_pipeline) in a fresh
process, from scratch: with the ideal tracks, with the defaults (the back end beside the front end:
pipeline.stream), and with the defaults but `stream: false` (the stages one after the other: the files must
be the streamed run's, byte for byte; its front end has the machine to itself, and gives the 10 ms target's
figure). Printed per render and run: keyframes per second, the largest keyframe gap and the
largest while the platform moves (ground-truth speed > 5 cm/s or rotation > 0.3 deg over the gap), track
length in keyframes (median, 90th percentile), the measured length over the simulator's bound (the keyframes
from a track's first observation until its point leaves the image; the room is convex, so nothing occludes),
final ATE (trajectory.tum) and real-time ATE (trajectory_newest.tum) in % of the path (posyaw) with their
ratio to the ideal-tracks run, the stages' times (track, preintegrate, optimize; evaluation apart; with the
back end beside the front end, pipeline.stream, optimize is what is left after the front end), the
front end's wall time per frame (decoding included) and its parts, and the real-time factor of the three
stages (the data's duration over their time). Then whether the back end ran beside the front end, and,
for the back end's diagnosis, the real-time estimate's worst keyframes (t s from the first frame, error m)
and its largest jumps (the growth of its error from the previous keyframe: where it breaks away, whatever
the alignment), and the final estimate's worst keyframes.
Timings are medians over --repeats runs, the three kinds interleaved; the machine's load is printed with them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this tree's vio_cli (also in the --worker processes)
DATA = REPO.parent / "shared" / "data"
CACHE = REPO / "benchmarks" / "renders"
COMMAND = "python benchmarks/bench_end_to_end.py"

SEQUENCES = {"v1_02": ("euroc_v1_02", 0.0), "mh_03": ("euroc_mh_03", 7.5)}  # recording, start (s)
EUROC_CAMERA = ["camera.focal_length=458.0", "camera.principal_point=[367.2,248.4]",
                "camera.distortion=[-0.2834,0.0740,0.0002,0.00002]"]
RENDER = ["render.enabled=true", "render.texture=photographic", "render.blur_exposure_s=0.005",
          "render.blur_samples=8", "render.noise_shot_sigma=2", "render.noise_read_sigma=1.5"]
IDEAL_TRACKS = ["camera.keyframe_rate_hz=5", "camera.max_observations_per_frame=60"]
VARIANTS = {
    "base": EUROC_CAMERA,
    "light": EUROC_CAMERA + ["render.vignetting=0.5", "render.gain_amplitude=0.3", "render.gain_period_s=4.0"],
    "fisheye": ["camera.camera_model=equidistant", "camera.focal_length=300.0", "camera.distortion=[0,0,0,0]"],
}
MOVING_SPEED, MOVING_ROTATION_DEG = 0.05, 0.3
TARGETS = dict(final_ratio=1.5, final_percent=0.5, realtime_percent=1.0, track_median=5.0, realtime_factor=4.0,
               frontend_ms=10.0)


# ------------------------------------------------------------------------------------------------ renders

def simulation_config(sequence: str, variant: str, seconds: float):
    from vio_cli.config import load_config
    from vio_cli.simulation.config import SimulationConfig

    _, start = SEQUENCES[sequence]
    sets = [*RENDER, *IDEAL_TRACKS, *VARIANTS[variant], f"from_recording.start_s={start}",
            f"from_recording.duration_s={seconds}"]
    return load_config(SimulationConfig, REPO / "configs" / "simulation.yaml", sets)


def cached_render(sequence: str, variant: str, seconds: float, rebuild: bool, cache: Path = CACHE) -> Path:
    """The render's folder in `cache`, built when missing or made with another config."""
    import yaml

    from vio_cli.simulation.dataset import _plain, simulate_from_recording, write_dataset

    cfg = simulation_config(sequence, variant, seconds)
    folder = cache / f"{sequence}_{variant}_{seconds:g}s"
    record = folder / "simulation.yaml"
    if not rebuild and record.is_file() and (folder / "mav0" / "cam0" / "data").is_dir():
        if yaml.safe_load(record.read_text())["config"] == _plain(dataclasses.asdict(cfg)):
            return folder
    source = DATA / SEQUENCES[sequence][0]
    print(f"rendering {folder.name} along {source} ({seconds:g} s; minutes) ...", flush=True)
    t0 = time.perf_counter()
    cache.mkdir(parents=True, exist_ok=True)
    write_dataset(simulate_from_recording(source, cfg, seed=0), folder)
    print(f"  {time.perf_counter() - t0:.0f} s", flush=True)
    return folder


# ------------------------------------------------------------------------------------------------- a run

def pipeline_config(folder: Path, frontend_sets: list[str]) -> Path:
    """configs/pipeline.yaml, or with --set: a copy in `folder` whose front end is configs/frontend.yaml with
    those keys set (the other stages' configs as they are)."""
    import yaml

    from vio_cli.config import load_config
    from vio_cli.frontend.config import FrontendConfig

    configs = REPO / "configs"
    if not frontend_sets:
        return configs / "pipeline.yaml"
    load_config(FrontendConfig, configs / "frontend.yaml", frontend_sets)  # the keys and values are valid
    frontend = yaml.safe_load((configs / "frontend.yaml").read_text())
    for item in frontend_sets:
        key, value = item.split("=", 1)
        *sections, name = key.split(".")
        node = frontend
        for section in sections:
            node = node[section]
        node[name] = yaml.safe_load(value)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "frontend.yaml").write_text(yaml.safe_dump(frontend, sort_keys=False))
    pipeline = yaml.safe_load((configs / "pipeline.yaml").read_text())
    for stage in ("preintegrate", "optimize", "evaluate"):
        pipeline[stage] = str(configs / pipeline[stage])
    pipeline["track"] = str(folder / "frontend.yaml")
    (folder / "pipeline.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))
    return folder / "pipeline.yaml"


def worker(dataset: str, out: str, use_tracks: bool, config: Path) -> None:
    """`vio run DATASET -o OUT [--tracks]` in this process (what the CLI calls); its figures as JSON."""
    t_start = time.perf_counter()
    from vio_cli.config import load_config
    from vio_cli.pipeline.config import PipelineConfig
    from vio_cli.pipeline.runner import run_pipeline, run_stage

    summaries = {}

    def execute(stage, hooks):
        summaries[stage.name] = run_stage(stage, hooks)
        return summaries[stage.name]

    result = run_pipeline(Path(dataset), Path(out), load_config(PipelineConfig, config), config.parent,
                          execute=execute, use_dataset_tracks=use_tracks)
    doc = {"stages": {o.name: o.seconds for o in result.outcomes if o.status == "ran"},
           "wall_s": time.perf_counter() - t_start}
    if "optimize" in summaries:  # the back end beside the front end (pipeline.stream), or why not
        doc["streamed"] = summaries["optimize"].streamed
    if "track" in summaries:
        s = summaries["track"].result.stats
        parts = ("time", "decode", "detect", "track", "reject", "keyframe")
        doc["frontend"] = {"frames": len(s), **{f"{k}_ms": float(getattr(s, f"{k}_ms").mean()) for k in parts}}
    print(json.dumps(doc))


def run_once(dataset: Path, out: Path, use_tracks: bool, config: Path) -> dict:
    cmd = [sys.executable, __file__, "--worker", str(dataset), str(out), "--config", str(config)] + \
        (["--tracks"] if use_tracks else [])
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        return {"failed": (done.stderr.strip().splitlines() or ["?"])[-1], "exit": done.returncode}
    doc = json.loads(done.stdout.strip().splitlines()[-1])
    doc["process_s"] = time.perf_counter() - t0
    return doc


# ---------------------------------------------------------------------------------------------- figures

def ate_per_keyframe(tum: Path, gt) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(times s, translation error m per pose after a posyaw alignment, the error's growth from the previous
    pose (m: where an estimate jumps or runs away, whatever the alignment), path length m of the ground truth)."""
    from vio_cli.data import Trajectory
    from vio_cli.evaluation.absolute import ate_errors
    from vio_cli.evaluation.alignment import fit_alignment
    from vio_cli.evaluation.association import associate
    from vio_cli.evaluation.data import as_pose_trajectory
    from vio_cli.io.tum import read_tum

    est = as_pose_trajectory(read_tum(tum))
    pair = associate(est, as_pose_trajectory(Trajectory(gt.t_ns * 1e-9, gt.p, gt.R)), "interpolate", 0.01)
    aligned = fit_alignment(pair.est, pair.gt, "posyaw").apply(pair.est)
    err, _ = ate_errors(aligned, pair.gt)
    e = np.asarray(aligned.positions_xyz) - np.asarray(pair.gt.positions_xyz)
    growth = np.concatenate([[0.0], np.linalg.norm(np.diff(e, axis=0), axis=1)])
    return np.asarray(pair.est.timestamps), err, growth, float(pair.gt.path_length)


def keyframe_gaps(kf_t_ns: np.ndarray, gt) -> dict:
    """Keyframe rate and gaps; 'moving': the platform moved during the gap (ground-truth speed or rotation)."""
    from vio_cli.data import interpolate_groundtruth
    from vio_cli.geometry import so3

    gaps = np.diff(kf_t_ns) * 1e-9
    speed = np.linalg.norm(gt.v, axis=1)
    moving = np.zeros(len(gaps), bool)
    ends = interpolate_groundtruth(gt, kf_t_ns)
    R = ends.R
    for i in range(len(gaps)):
        inside = (gt.t_ns >= kf_t_ns[i]) & (gt.t_ns <= kf_t_ns[i + 1])
        turn = np.degrees(np.linalg.norm(so3.log(R[i].T @ R[i + 1])))
        moving[i] = (inside.any() and speed[inside].max() > MOVING_SPEED) or turn > MOVING_ROTATION_DEG
    span = (kf_t_ns[-1] - kf_t_ns[0]) * 1e-9
    return {"keyframes": len(kf_t_ns), "per_s": (len(kf_t_ns) - 1) / span, "max_gap": float(gaps.max()),
            "max_gap_moving": float(gaps[moving].max()) if moving.any() else 0.0,
            "still_keyframes": int((~moving).sum()), "mean_gap_moving": float(gaps[moving].mean()) if moving.any()
            else 0.0}


def visibility_bound(sim, tracks) -> tuple[np.ndarray, np.ndarray]:
    """Per track of `tracks` (feature ids in increasing order): keyframes observed, and the bound: keyframes
    from its first observation until its point (back-projected there through the true pose) leaves the image
    at some frame (8 px margin): vio_cli.studies.frontend_groundtruth.frames_in_view counting keyframes."""
    from vio_cli.studies.frontend_groundtruth import frames_in_view

    counts = np.unique(tracks.feature_id, return_counts=True)[1]
    return counts, frames_in_view(sim, tracks, counted=np.isin(sim.frame_stamp_ns, np.unique(tracks.t_ns)))


def measure(dataset: Path, out: Path, sim, runs: list[dict], use_tracks: bool) -> dict:
    from vio_cli.io.dataset import open_dataset
    from vio_cli.io.tracks import read_tracks

    gt = open_dataset(dataset).groundtruth()
    tracks = read_tracks(dataset / "tracks.csv" if use_tracks else out / "tracks.csv")
    frames = open_dataset(dataset).camera_frames().t_ns
    duration = (frames[-1] - frames[0]) * 1e-9
    doc = keyframe_gaps(np.unique(tracks.t_ns), gt)
    lengths = tracks.track_lengths()
    doc.update(track_median=float(np.median(lengths)), track_p90=float(np.percentile(lengths, 90)))
    if not use_tracks:
        measured, bound = visibility_bound(sim, tracks)
        doc.update(bound_ratio=float(measured.sum() / bound.sum()), bound_median=float(np.median(bound)))
    for name, key in (("trajectory.tum", "final"), ("trajectory_newest.tum", "realtime")):
        t, err, growth, path = ate_per_keyframe(out / name, gt)
        doc[key] = float(np.sqrt(np.mean(err ** 2)))
        doc[f"{key}_percent"] = 100 * doc[key] / path
        worst = np.argsort(err)[::-1][:3]
        doc[f"{key}_worst"] = [(float(t[i] - frames[0] * 1e-9), float(err[i])) for i in worst]
        jumps = np.argsort(growth)[::-1][:3]
        doc[f"{key}_jumps"] = [(float(t[i] - frames[0] * 1e-9), float(growth[i])) for i in jumps]
    med = lambda key: float(np.median([r["stages"].get(key, 0.0) for r in runs]))  # noqa: E731
    doc["stages"] = {k: med(k) for k in ("track", "preintegrate", "optimize", "evaluate")}
    doc["realtime_factor"] = duration / sum(doc["stages"][k] for k in ("track", "preintegrate", "optimize"))
    doc["duration"] = duration
    doc["streamed"] = "; ".join(sorted({r.get("streamed") or "stages one after the other" for r in runs}))
    if "frontend" in runs[0]:
        fe = {k: float(np.median([r["frontend"][k] for r in runs])) for k in runs[0]["frontend"]}
        fe["wall_ms"] = 1e3 * doc["stages"]["track"] / fe["frames"]
        doc["frontend"] = fe
    return doc


def row(name: str, d: dict, ideal: dict | None) -> str:
    def ratio(key):
        return f"{d[key] / ideal[key]:.2f}x" if ideal and ideal.get(key) else "-"

    st = d["stages"]
    fe = d.get("frontend")
    return (f"| {name} | {d['per_s']:.2f} | {d['max_gap']:.2f} / {d['max_gap_moving']:.2f} | {d['still_keyframes']} "
            f"| {d['track_median']:.0f} / {d['track_p90']:.0f} | "
            + (f"{d['bound_ratio']:.2f} (bound median {d['bound_median']:.0f}) | " if "bound_ratio" in d else "- | ")
            + f"{d['final']:.3f} m {d['final_percent']:.2f} % ({ratio('final')}) | "
            f"{d['realtime']:.3f} m {d['realtime_percent']:.2f} % ({ratio('realtime')}) | "
            f"{st['track']:.1f} / {st['preintegrate']:.1f} / {st['optimize']:.1f} ({st['evaluate']:.1f}) | "
            + (f"{fe['wall_ms']:.1f} = {fe['decode_ms']:.1f} + {fe['time_ms']:.1f} | " if fe else "- | ")
            + f"{d['realtime_factor']:.1f}x |")


def staged_config(config: Path, folder: Path) -> Path:
    """A copy of pipeline config `config` with `stream: false` (the stages one after the other), in `folder`."""
    import yaml

    pipeline = yaml.safe_load(config.read_text())
    for stage in ("track", "preintegrate", "optimize", "evaluate"):
        if pipeline.get(stage):
            pipeline[stage] = str((config.parent / pipeline[stage]).resolve())
    pipeline["stream"] = False
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "pipeline.yaml").write_text(yaml.safe_dump(pipeline, sort_keys=False))
    return folder / "pipeline.yaml"


SAME_FILES = ("tracks.csv", "preintegrated.npz", "trajectory.tum", "trajectory_newest.tum", "states.csv")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=40.0, help="length of each render (s)")
    ap.add_argument("--sequences", default=",".join(SEQUENCES))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--repeats", type=int, default=1, help="runs of each vio run (timings: medians)")
    ap.add_argument("--rebuild", action="store_true", help="render again even when cached")
    ap.add_argument("--cache", type=Path, default=CACHE, help="folder of the cached renders")
    ap.add_argument("--render-only", action="store_true", help="build the renders, run nothing")
    ap.add_argument("--keep", default=None, help="write the runs' outputs under this folder (else a temporary one)")
    ap.add_argument("--set", dest="frontend_sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a front-end config key for the defaults' runs (e.g. keyframes.max_time_gap_s=0.3)")
    ap.add_argument("--config", type=Path, default=REPO / "configs" / "pipeline.yaml", help=argparse.SUPPRESS)
    ap.add_argument("--worker", nargs=2, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--tracks", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(*args.worker, args.tracks, args.config)
    sequences, variants = args.sequences.split(","), args.variants.split(",")
    missing = [SEQUENCES[s][0] for s in sequences if not (DATA / SEQUENCES[s][0]).is_dir()]
    if missing:
        sys.exit(f"{DATA}/{missing[0]} is absent (expected beside the clone in ../shared/data)")
    from vio_cli.simulation.dataset import load_simulated

    header = ("| render, run | keyframes/s | largest gap / while moving (s) | still kf gaps | track length kf median "
              "/ p90 | length / visibility bound | final ATE (vs ideal) | real-time ATE (vs ideal) | track / "
              "preintegrate / optimize (evaluate) s | front end ms/frame = decode + processing | real-time factor |\n"
              "|---|---|---|---|---|---|---|---|---|---|---|")
    lines, notes, checks = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep) if args.keep else Path(tmp)
        warm = not args.render_only
        config = pipeline_config(Path(tmp) / "configs", args.frontend_sets)
        staged = staged_config(config, Path(tmp) / "staged")
        for seq in sequences:
            for variant in variants:
                dataset = cached_render(seq, variant, args.seconds, args.rebuild, args.cache)
                if args.render_only:
                    continue
                if warm:  # numba's compiled kernels cached on disk, the files in the page cache: as a user's 2nd run
                    run_once(dataset, Path(tmp) / "warm-up", False, config)
                    warm = False
                sim = load_simulated(dataset)
                docs = {}
                kinds = (("ideal tracks", True, config, "ideal"), ("defaults", False, config, "defaults"),
                         ("defaults, stages in turn", False, staged, "staged"))
                every = {label: [] for label, *_ in kinds}
                for k in range(args.repeats):  # interleaved: the machine's drift hits every kind of run alike
                    for label, use_tracks, cfg, tag in kinds:
                        if not every[label] or "failed" not in every[label][-1]:
                            out = root / f"{dataset.name}_{tag}_{k}"
                            every[label].append(run_once(dataset, out, use_tracks, cfg))
                for label, use_tracks, _, tag in kinds:
                    runs = every[label]
                    out = root / f"{dataset.name}_{tag}_{len(runs) - 1}"
                    name = f"{seq} {variant}, {label}"
                    if "failed" in runs[-1]:
                        lines.append(f"| {name} | failed (exit {runs[-1]['exit']}): {runs[-1]['failed']} |")
                        print(lines[-1], flush=True)
                        continue
                    docs[label] = measure(dataset, out, sim, runs, use_tracks)
                    lines.append(row(name, docs[label], docs.get("ideal tracks") if not use_tracks else None))
                    print(lines[-1], flush=True)
                    d = docs[label]
                    if tag == "staged" and "defaults" in docs:  # the streamed run's files, byte for byte
                        streamed = root / f"{dataset.name}_defaults_{len(runs) - 1}"
                        same = all((out / f).read_bytes() == (streamed / f).read_bytes() for f in SAME_FILES)
                        notes.append(f"{name}: {', '.join(SAME_FILES)} {'identical' if same else 'DIFFER'} to the "
                                     f"streamed run's; whole run {d['realtime_factor']:.2f}x here, "
                                     f"{docs['defaults']['realtime_factor']:.2f}x streamed")
                    if tag == "staged":
                        continue
                    notes.append(f"{name}: real-time worst keyframes (t s, m) "
                                 + ", ".join(f"{t:.1f}: {e:.3f}" for t, e in d["realtime_worst"])
                                 + "; its largest jumps "
                                 + ", ".join(f"{t:.1f}: {e:.3f}" for t, e in d["realtime_jumps"])
                                 + "; final worst "
                                 + ", ".join(f"{t:.1f}: {e:.3f}" for t, e in d["final_worst"])
                                 + f"; back end: {d['streamed']}"
                                 + ("; front end parts ms: " + ", ".join(
                                     f"{k} {d['frontend'][k + '_ms']:.2f}" for k in ("detect", "track", "reject",
                                                                                     "keyframe"))
                                    if "frontend" in d else ""))
                if "defaults" in docs and "ideal tracks" in docs:
                    checks.append((f"{seq} {variant}", docs["defaults"], docs["ideal tracks"],
                                   docs.get("defaults, stages in turn")))
    load = os.getloadavg()
    print(f"\ncommand: {COMMAND} --seconds {args.seconds:g} --sequences {args.sequences} --variants {args.variants} "
          f"--repeats {args.repeats}" + "".join(f" --set {item}" for item in args.frontend_sets))
    print(f"machine: {os.cpu_count()} cores, load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}")
    print(header)
    print("\n".join(lines))
    print()
    print("\n".join(notes))
    print()
    for name, d, ideal, alone in checks:
        # the front end's own cost: its wall time per frame where it has the machine to itself (the stages in
        # turn); beside the back end it shares the cores
        frontend_ms = (alone or d)["frontend"]["wall_ms"]
        verdicts = [
            ("final ATE <= 1.5x ideal", d["final"] <= TARGETS["final_ratio"] * ideal["final"]),
            ("final <= 0.5 % of path", d["final_percent"] <= TARGETS["final_percent"]),
            ("real-time <= 1 % of path", d["realtime_percent"] <= TARGETS["realtime_percent"]),
            ("track median >= 5 kf", d["track_median"] >= TARGETS["track_median"]),
            (">= 4x real time", d["realtime_factor"] >= TARGETS["realtime_factor"]),
            ("front end <= 10 ms/frame", frontend_ms <= TARGETS["frontend_ms"]),
        ]
        print(f"targets {name}: " + "; ".join(f"{label} {'met' if ok else 'NOT met'}" for label, ok in verdicts))


if __name__ == "__main__":
    main()
