"""The online estimate on real motion (benchmarks/bench_online.py, bench_vs_gtsam.py): streams of
keyframe tracks along real EuRoC IMU recordings, cut at still and moving starts, run through
`vio preintegrate` and `vio optimize` as a user runs them (the pipeline functions the CLI calls, on
folders), and scored on the final (trajectory.tum) and the real-time (trajectory_newest.tum) estimate.

Streams (`STREAMS`), built once into a cache folder:
* `<recording> sim`: `vio simulate --from RECORDING` with keyframes at 5 Hz, 60 observations each,
  a track surviving a keyframe with p = 0.9 (the simulator's other defaults: features spread over the
  image, landmarks on walls, floor and ceiling);
* `<recording> semireal`: the same with configs/simulation_semireal.yaml (random new features, 5 px
  border, 0.3 m depth, a 2 m box, EuRoC's focal length: tracks shaped like ../shared/data's
  euroc_v1_02_semireal);
* `v1_02 shared semireal`: ../shared/data/euroc_v1_02_semireal itself (its own tracks).
Starts: the still start (the first keyframe) and moving starts every MOVING_START_EVERY_S (the first
keyframe from there on where the true speed is at least MIN_START_SPEED), each run covering at most
WINDOW_S seconds and at least MIN_WINDOW_S.
"""

from __future__ import annotations

import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from vio_cli.backend.config import OptimizeConfig
from vio_cli.config import load_config
from vio_cli.data import Tracks, interpolate_groundtruth
from vio_cli.evaluation.alignment import posyaw_alignment
from vio_cli.imu.config import ImuConfig
from vio_cli.io.atomic import atomic_write_text
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import VioError
from vio_cli.io.tracks import format_tracks, read_tracks
from vio_cli.io.tum import read_tum
from vio_cli.pipeline.hooks import Hooks
from vio_cli.pipeline.optimize import run_optimize
from vio_cli.pipeline.preintegrate import KeyframeSchedule, run_preintegrate

REPO = Path(__file__).resolve().parents[2]
DATA = REPO.parent / "shared" / "data"
CONFIGS = REPO / "configs"
STREAM_SETS = ["camera.keyframe_rate_hz=5", "camera.max_observations_per_frame=60", "camera.track_survival=0.9"]
MOVING_START_EVERY_S = 10.0
MIN_START_SPEED = 0.2  # m/s
WINDOW_S = 60.0
MIN_WINDOW_S = 30.0


@dataclass(frozen=True)
class Stream:
    name: str
    recording: str  # folder under ../shared/data
    semireal: bool = False  # configs/simulation_semireal.yaml
    shared: bool = False  # the recording folder itself holds the tracks (no simulation)


STREAMS = (Stream("v1_02 sim", "euroc_v1_02"), Stream("mh_03 sim", "euroc_mh_03"),
           Stream("v1_02 semireal", "euroc_v1_02", semireal=True),
           Stream("mh_03 semireal", "euroc_mh_03", semireal=True),
           Stream("v1_02 shared semireal", "euroc_v1_02_semireal", shared=True))


def stream_folder(stream: Stream, cache: Path) -> Path:
    """The stream's dataset folder, simulated into `cache` the first time."""
    if stream.shared:
        return DATA / stream.recording
    from vio_cli.simulation.config import SimulationConfig
    from vio_cli.simulation.dataset import simulate_from_recording, write_dataset

    folder = cache / stream.name.replace(" ", "_")
    if not (folder / "tracks.csv").is_file():
        config = load_config(SimulationConfig, CONFIGS / "simulation_semireal.yaml" if stream.semireal else None,
                             STREAM_SETS)
        write_dataset(simulate_from_recording(DATA / stream.recording, config, 0), folder)
    return folder


@dataclass(frozen=True)
class Start:
    label: str  # "still" or "moving 20 s"
    keyframe_t_ns: int
    end_t_ns: int


def starts(folder: Path) -> list[Start]:
    """The still start and the moving starts of a stream (see the module's docstring)."""
    kt = np.unique(read_tracks(folder / "tracks.csv").t_ns)
    gt = open_dataset(folder).groundtruth()
    kt = kt[gt.covers(kt)]
    speed = np.linalg.norm(interpolate_groundtruth(gt, kt).v, axis=1)
    end = int(kt[-1])

    def window(t0: int) -> int:
        return min(end, t0 + int(WINDOW_S * 1e9))

    out = [Start("still", int(kt[0]), window(int(kt[0])))]
    at = kt[0] + MOVING_START_EVERY_S * 1e9
    while end - at >= MIN_WINDOW_S * 1e9:
        candidates = np.flatnonzero((kt >= at) & (speed >= MIN_START_SPEED))
        if len(candidates) and end - kt[candidates[0]] >= MIN_WINDOW_S * 1e9:
            t0 = int(kt[candidates[0]])
            out.append(Start(f"moving {(t0 - kt[0]) * 1e-9:.0f} s", t0, window(t0)))
        at += MOVING_START_EVERY_S * 1e9
    return out


def cut(folder: Path, start: Start, cache: Path, stream: Stream) -> Path:
    """A dataset folder of the start's window: the stream's mav0 (linked) and its tracks in the window."""
    def window(trk: Tracks) -> Tracks:
        return trk.select(np.flatnonzero((trk.t_ns >= start.keyframe_t_ns) & (trk.t_ns <= start.end_t_ns)))

    return _derived_folder(folder, cache / "starts" / stream.name.replace(" ", "_") / f"{start.keyframe_t_ns}",
                           window)


def _derived_folder(folder: Path, target: Path, derive: Callable[[Tracks], Tracks]) -> Path:
    """`target`: `folder`'s mav0 (linked) and derive(its tracks), made once (tracks.csv written last,
    atomically: a folder with one is whole)."""
    if not (target / "tracks.csv").is_file():
        target.mkdir(parents=True, exist_ok=True)
        if not (target / "mav0").exists():
            os.symlink((folder / "mav0").resolve(), target / "mav0")
        atomic_write_text(target / "tracks.csv", format_tracks(derive(read_tracks(folder / "tracks.csv"))))
    return target


def with_front_end_ids(cut_folder: Path, max_gap_keyframes: int) -> Path:
    """A copy of a cut whose tracks are renumbered as a real front end's (Tracks.split_at_gaps): a
    simulator gives a landmark seen again after a gap its old id, a front end that lost it a new one.
    Beside the cut, its mav0 linked."""
    return _derived_folder(cut_folder, cut_folder.parent / f"{cut_folder.name}_gap{max_gap_keyframes}",
                           lambda trk: trk.split_at_gaps(max_gap_keyframes))


@dataclass
class OnlineRun:
    """One run of `vio optimize` on a cut, scored against the ground truth."""

    exit_code: int = 0  # 0, or 3 (a numerical failure, BackendError) / 2 (refused input)
    error: str = ""
    init: str = ""  # the initialisation used (auto: what it chose)
    path_m: float = float("nan")
    final_percent: float = float("nan")  # ATE (posyaw) of trajectory.tum / path length
    realtime_percent: float = float("nan")  # ... of trajectory_newest.tum
    realtime_max_percent: float = float("nan")  # its largest error at any keyframe / path length
    health_failed: int = 0  # updates whose health check failed
    health_repaired: int = 0
    warned: bool = False  # vio optimize warned that the health check failed during the run
    update_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per keyframe: update + check + repair
    optimize_s: float = float("nan")  # wall-clock of run_optimize (loading, init, updates, marginals, writing)
    marginals_s: float = float("nan")  # of it, the real-time marginals (covariance.csv)
    duration_s: float = float("nan")  # of the estimated keyframes

    @property
    def realtime_factor(self) -> float:
        return self.duration_s / self.optimize_s


def ate_percent(t_s: np.ndarray, p: np.ndarray, gt, path_m: float) -> tuple[float, float]:
    """(RMSE, max) of the posyaw-aligned position error over the path length, in %."""
    p_gt = interpolate_groundtruth(gt, np.round(t_s * 1e9).astype(np.int64)).p
    R, t = posyaw_alignment(p, p_gt)
    err = np.linalg.norm(p @ R.T + t - p_gt, axis=1)
    return 100 * float(np.sqrt(np.mean(err ** 2))) / path_m, 100 * float(err.max()) / path_m


def run_online(cut_folder: Path, out_name: str, init: str, sets: tuple[str, ...] = (),
               config: Path | None = None) -> OnlineRun:
    """`vio preintegrate` (the cut's keyframes, zero bias) and `vio optimize [--config CONFIG] --set
    init=INIT --set ...` on a cut folder, as the CLI runs them; the outputs go to cut_folder/out_name."""
    pre = cut_folder / "preintegrated.npz"
    if not pre.is_file():
        run_preintegrate(cut_folder, pre, ImuConfig(), KeyframeSchedule(file=cut_folder / "tracks.csv"))
    cfg = load_config(OptimizeConfig, config, [f"init={init}", *sets])
    out = cut_folder / out_name
    warnings: list[str] = []
    run = OnlineRun()
    t0 = time.perf_counter()
    try:
        result = run_optimize(cut_folder, pre, cut_folder / "tracks.csv", out, cfg, Hooks(warn=warnings.append))
    except VioError as exc:
        run.exit_code, run.error = exc.exit_code, str(exc)
        return run
    except Exception as exc:  # noqa: BLE001 - a crash is a result of the benchmark, reported as such
        run.exit_code, run.error = 1, "".join(traceback.format_exception_only(exc)).strip()
        return run
    run.optimize_s = time.perf_counter() - t0
    res = result.result
    info = yaml.safe_load((out / "run.yaml").read_text())
    run.init = info["initial_state"]["source"]
    gt = open_dataset(cut_folder).groundtruth()
    final, newest = read_tum(out / "trajectory.tum"), read_tum(out / "trajectory_newest.tum")
    p_gt = interpolate_groundtruth(gt, res.t_ns).p
    run.path_m = float(np.sum(np.linalg.norm(np.diff(p_gt, axis=0), axis=1)))
    run.final_percent, _ = ate_percent(final.t_s, final.p, gt, run.path_m)
    run.realtime_percent, run.realtime_max_percent = ate_percent(newest.t_s, newest.p, gt, run.path_m)
    run.health_failed, run.health_repaired = info["health"]["failed_updates"], info["health"]["repaired"]
    run.warned = any("health check failed" in w for w in warnings)
    run.update_ms = res.timing_update_ms + res.timing_check_ms + res.timing_repair_ms
    run.marginals_s = float(np.sum(res.stats["covariance_ms"])) / 1e3
    run.duration_s = (res.t_ns[-1] - res.t_ns[0]) * 1e-9
    return run
