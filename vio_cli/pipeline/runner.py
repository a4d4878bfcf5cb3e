"""Chain track -> preintegrate -> optimize -> evaluate like `make` would.

A stage runs when one of its outputs is missing, older than one of its inputs
(dataset files, the previous stage's outputs, its config file), or was made with other
arguments (recorded in OUT/.vio-run/<stage>.args); otherwise it is skipped and said so.
Each stage is the very subcommand a user would type (so `vio run` writes exactly the
files the single commands write); every file is written atomically by that command, so
an interrupted run leaves complete files or none, and the next run resumes from the
first stage whose outputs are not complete and fresh.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from vio_cli.io.atomic import atomic_write_text
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import groundtruth_path, mav0
from vio_cli.pipeline.config import PipelineConfig

STAGES = ("track", "preintegrate", "optimize", "evaluate")

OPTIMIZE_OUTPUTS = ("trajectory.tum", "states.csv", "covariance.csv", "trajectory_newest.tum", "timing.csv",
                    "run.yaml")  # = vio_cli.backend.outputs.OUTPUT_FILES (without importing gtsam here)


@dataclass(frozen=True)
class Stage:
    name: str
    args: tuple[str, ...]  # argv of `vio <name> ...`
    inputs: tuple[Path, ...]
    outputs: tuple[Path, ...]


@dataclass
class StageOutcome:
    name: str
    status: str  # "ran", "skipped", "not applicable"
    reason: str
    seconds: float = 0.0


@dataclass
class RunResult:
    out_dir: Path
    outcomes: list[StageOutcome] = field(default_factory=list)
    metrics: dict | None = None


def _config_arg(cfg_dir: Path | None, name: str | None) -> tuple[tuple[str, ...], tuple[Path, ...]]:
    if cfg_dir is None or name is None:
        return (), ()
    path = (cfg_dir / name).resolve()
    if not path.is_file():
        raise InputError(cfg_dir / name, "config file named by the pipeline config not found")
    return ("--config", str(path)), (path,)


def plan_stages(dataset: Path, out_dir: Path, cfg: PipelineConfig, cfg_dir: Path | None,
                use_dataset_tracks: bool = False) -> list[Stage]:
    """The four stages with their argv, inputs and outputs (evaluate only with ground truth)."""
    root = mav0(dataset)
    gt = groundtruth_path(dataset)
    has_gt = gt.is_file()
    imu_csv, imu_yaml = root / "imu0" / "data.csv", root / "imu0" / "sensor.yaml"
    cam_csv, cam_yaml = root / "cam0" / "data.csv", root / "cam0" / "sensor.yaml"
    stages: list[Stage] = []

    if use_dataset_tracks:
        tracks = Path(dataset) / "tracks.csv"
        if not tracks.is_file():
            raise InputError(tracks, "--tracks given but the dataset holds no tracks.csv")
    else:
        tracks = out_dir / "tracks.csv"
        cargs, cin = _config_arg(cfg_dir, cfg.track)
        stages.append(Stage("track", (str(dataset), "-o", str(tracks)) + cargs,
                            (cam_csv, cam_yaml, imu_csv) + cin, (tracks, out_dir / "frontend_stats.csv")))

    pre = out_dir / "preintegrated.npz"
    cargs, cin = _config_arg(cfg_dir, cfg.preintegrate)
    if cfg.preintegration_bias == "groundtruth":
        if not has_gt:
            raise InputError(gt, "pipeline config asks for preintegration_bias: groundtruth, but there is none")
        bias_args, bias_in = ("--bias-from-groundtruth",), (gt,)
    else:
        bias_args, bias_in = ("--bias-gyro", "0,0,0", "--bias-acc", "0,0,0"), ()
    stages.append(Stage("preintegrate", (str(dataset), "--keyframes", str(tracks)) + bias_args + ("-o", str(pre)) + cargs,
                        (tracks, imu_csv, imu_yaml) + bias_in + cin, (pre,)))

    init = cfg.init if cfg.init != "auto" else ("groundtruth" if has_gt else "static")
    cargs, cin = _config_arg(cfg_dir, cfg.optimize)
    stages.append(Stage("optimize", (str(dataset), "--preintegrated", str(pre), "--tracks", str(tracks), "-o",
                                     str(out_dir), "--init", init) + cargs,
                        (pre, tracks, cam_yaml, imu_yaml) + ((gt,) if init == "groundtruth" else ()) + cin,
                        tuple(out_dir / f for f in OPTIMIZE_OUTPUTS)))

    if has_gt:
        cargs, cin = _config_arg(cfg_dir, cfg.evaluate)
        ev = out_dir / "evaluation"
        stages.append(Stage("evaluate", (str(out_dir), str(dataset), "-o", str(ev), "--align", cfg.align) + cargs,
                            tuple(out_dir / f for f in OPTIMIZE_OUTPUTS) + (gt,) + cin, (ev / "metrics.json",)))
    return stages


def _args_stamp(out_dir: Path, stage: Stage) -> Path:
    return out_dir / ".vio-run" / f"{stage.name}.args"


def why_stale(out_dir: Path, stage: Stage) -> str | None:
    """None when the stage's outputs are complete and newer than its inputs, else the reason."""
    missing = [p for p in stage.outputs if not p.is_file()]
    if missing:
        return f"{missing[0].name} missing"
    stamp = _args_stamp(out_dir, stage)
    if not stamp.is_file() or stamp.read_text() != json.dumps(stage.args):
        return "arguments changed"
    oldest_out = min(p.stat().st_mtime_ns for p in stage.outputs)
    for p in stage.inputs:
        if p.is_file() and p.stat().st_mtime_ns > oldest_out:
            return f"{p.name} is newer than its outputs"
    return None


def run_pipeline(dataset: Path, out_dir: Path, cfg: PipelineConfig, cfg_dir: Path | None,
                 execute: Callable[[str, tuple[str, ...]], None], from_stage: str | None = None,
                 use_dataset_tracks: bool = False,
                 announce: Callable[[str], None] = lambda s: None) -> RunResult:
    """Run the stale stages in order; `execute(name, args)` runs one `vio <name> args...`."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stages = plan_stages(Path(dataset), out_dir, cfg, cfg_dir, use_dataset_tracks)
    if from_stage is not None and from_stage not in STAGES:
        raise InputError(None, f"--from-stage must be one of {', '.join(STAGES)}")
    forced = False
    result = RunResult(out_dir)
    names = [s.name for s in stages]
    for name in STAGES:
        if name not in names:
            why = "dataset has tracks.csv (--tracks)" if name == "track" else "no ground truth in the dataset"
            result.outcomes.append(StageOutcome(name, "not applicable", why))
    for stage in stages:
        forced = forced or stage.name == from_stage
        reason = f"--from-stage {from_stage}" if forced else why_stale(out_dir, stage)
        if reason is None:
            announce(f"[dim]{stage.name}: up to date, skipped[/dim]")
            result.outcomes.append(StageOutcome(stage.name, "skipped", "outputs newer than inputs and config"))
            continue
        announce(f"[bold]{stage.name}[/bold]: running ({reason})")
        t0 = time.perf_counter()
        execute(stage.name, stage.args)
        atomic_write_text(_args_stamp(out_dir, stage), json.dumps(stage.args))
        result.outcomes.append(StageOutcome(stage.name, "ran", reason, time.perf_counter() - t0))
    result.outcomes.sort(key=lambda o: STAGES.index(o.name))
    metrics = out_dir / "evaluation" / "metrics.json"
    if metrics.is_file():
        result.metrics = json.loads(metrics.read_text())
    return result
