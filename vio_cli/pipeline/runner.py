"""`vio run`: track -> preintegrate -> optimize -> evaluate, like `make` would.

A stage runs when one of its outputs is missing, older than one of its inputs (dataset files, the
previous stage's outputs, its config file), or was made with other parameters (recorded in
OUT/.vio-run/<stage>.args, with the stage's own `--set STAGE.KEY=VALUE` overrides); otherwise it is
skipped and said so. Each stage is the library call its subcommand makes (so `vio run` writes exactly
the files the single commands write); every file is written atomically, so an interrupted run leaves
complete files or none, and the next run resumes from the first stage whose outputs are not complete
and fresh.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

from vio_cli.config import ConfigError, load_config
from vio_cli.io.atomic import atomic_write_text, check_output_dir
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import InputError
from vio_cli.io.metrics import read_metrics_json
from vio_cli.pipeline.config import PipelineConfig
from vio_cli.pipeline.hooks import SILENT, Hooks
from vio_cli.pipeline.stage_graph import (
    EVALUATE,
    EVALUATION_DIR,
    OPTIMIZE,
    PREINTEGRATE,
    STAGE_NAMES,
    TRACK,
    TRACKS_FILE,
    StageSpec,
    dataset_parts,
)

STAMP_DIR = ".vio-run"


@dataclass(frozen=True)
class PlannedStage:
    spec: StageSpec
    inputs: tuple[Path, ...]
    outputs: tuple[Path, ...]
    params: dict  # what the stage runs with (a change re-runs it)
    run: Callable[[Hooks], object]  # runs the stage; returns its summary (with describe())

    @property
    def name(self) -> str:
        return self.spec.name


@dataclass
class StageOutcome:
    name: str
    status: str  # "ran", "skipped", "not applicable"
    reason: str
    seconds: float = 0.0
    summary: str = ""


@dataclass
class RunResult:
    out_dir: Path
    outcomes: list[StageOutcome] = field(default_factory=list)
    metrics: dict | None = None


def _config_file(cfg_dir: Path | None, name: str | None) -> Path | None:
    if cfg_dir is None or name is None:
        return None
    path = (cfg_dir / name).resolve()
    if not path.is_file():
        raise ConfigError(cfg_dir / name, "config file named by the pipeline config not found")
    return path


def split_overrides(overrides: Iterable[str]) -> tuple[tuple[str, ...], dict[str, tuple[str, ...]]]:
    """`vio run --set` items: those of the pipeline config (KEY=VALUE: `init=static`, `optimize=other.yaml`)
    and, per stage, those of its config (STAGE.KEY=VALUE: `optimize.solver=batch` -> {"optimize":
    ("solver=batch",)})."""
    pipeline: list[str] = []
    stages: dict[str, list[str]] = {}
    for item in overrides:
        stage, dot, rest = item.partition(".")
        if dot and stage.strip() in STAGE_NAMES and "=" in rest and "=" not in stage:
            stages.setdefault(stage.strip(), []).append(rest)
        else:
            pipeline.append(item)
    return tuple(pipeline), {name: tuple(items) for name, items in stages.items()}


def plan_stages(dataset: Path, out_dir: Path, cfg: PipelineConfig, cfg_dir: Path | None,
                use_dataset_tracks: bool = False, source_options: dict | None = None,
                stage_overrides: Mapping[str, Sequence[str]] | None = None) -> list[PlannedStage]:
    """The stages to chain, with their inputs, outputs and parameters (evaluate only with ground truth).
    Each stage's config file is read and validated here, before anything runs. `source_options` (a bag's
    topics, calibration files, clock: vio_cli.io.bag.BagDataset) open the dataset once for every stage,
    and are part of each stage's parameters (a changed topic re-runs the stages). `stage_overrides`:
    {stage: KEY=VALUE items} on that stage's config after its file (`vio run --set STAGE.KEY=VALUE`),
    part of its parameters (a changed one re-runs from that stage)."""
    from vio_cli.backend.config import OptimizeConfig
    from vio_cli.evaluation.config import EvaluateConfig
    from vio_cli.frontend.config import FrontendConfig
    from vio_cli.imu.config import ImuConfig

    dataset, out_dir = Path(dataset), Path(out_dir)
    stage_overrides = {name: tuple(items) for name, items in (stage_overrides or {}).items() if items}
    unknown = sorted(set(stage_overrides) - set(STAGE_NAMES))
    if unknown:
        raise ConfigError("--set", f"'{unknown[0]}' is not a stage (stages: {', '.join(STAGE_NAMES)})")

    def stage_config(cls, spec, path, *pipeline_keys):
        # the pipeline's own keys first (init, align), so that the stage's --set has the last word
        return load_config(cls, path, [*pipeline_keys, *stage_overrides.get(spec.name, ())],
                           set_prefix=f"{spec.name}.")

    if source_options:
        from vio_cli.io.bag import is_bag

        if not is_bag(dataset):
            option = next(iter(source_options)).replace("_", "-")
            raise InputError(dataset, f"--{option} applies to a ROS bag; this is a folder")
    ds = open_dataset(dataset, **(source_options or {}))
    source = ds if source_options else dataset  # what the stages open
    has_gt = ds.has_groundtruth()
    stages: list[PlannedStage] = []

    def plan(spec, config_path, params, run, tracks, **options):
        reads = tuple(tracks if name == TRACKS_FILE else out_dir / name for name in spec.reads)
        inputs = tuple(ds.file(part) for part in dataset_parts(spec, **options)) + reads + \
            ((config_path,) if config_path is not None else ())
        params = {"dataset": str(dataset), "config": None if config_path is None else str(config_path), **params}
        if spec.name in stage_overrides:  # only when given: the stamps of runs without stay valid
            params["set"] = list(stage_overrides[spec.name])
        if source_options:
            params["source"] = {k: list(v) if isinstance(v, tuple) else v for k, v in source_options.items()}
        stages.append(PlannedStage(spec, inputs, tuple(out_dir / name for name in spec.writes), params, run))

    # the back end beside the front end (pipeline.stream), when both run: started by the track stage, its
    # run collected by the optimize stage; the preintegrate stage, failing in between, stops it
    streaming: dict = {}

    def streamed_backend():
        from vio_cli.io.bag import is_bag
        from vio_cli.pipeline.stream import StreamedBackend, StreamJob, streams

        frames = len(ds.camera_frames().t_ns) // frontend_cfg.image.stride
        if not (cfg.stream and streams(opt_cfg, frames, bias_from_gt, not is_bag(dataset))):
            return None
        return StreamedBackend(StreamJob(str(dataset), str(out_dir), imu_cfg, opt_cfg))

    if use_dataset_tracks:
        if TRACK.name in stage_overrides:
            raise ConfigError("--set", f"key 'track.{stage_overrides[TRACK.name][0].split('=')[0]}': the front end "
                                       f"does not run with --tracks")
        tracks = dataset / TRACKS_FILE
        if not tracks.is_file():
            raise InputError(tracks, "--tracks given but the dataset holds no tracks.csv")
    else:
        tracks = out_dir / TRACKS_FILE
        path = _config_file(cfg_dir, cfg.track)
        frontend_cfg = stage_config(FrontendConfig, TRACK, path)

        def track(hooks):
            backend = streamed_backend()  # first: its start overlaps the front end's imports (one core busy)
            from vio_cli.pipeline.track import run_track
            try:
                run = run_track(source, tracks, frontend_cfg, hooks=hooks,
                                on_keyframe=None if backend is None else backend.keyframe)
            except BaseException:
                if backend is not None:
                    backend.close()
                raise
            if backend is not None:
                streaming["backend"] = backend
            return run

        plan(TRACK, path, {}, track, tracks)

    path = _config_file(cfg_dir, cfg.preintegrate)
    imu_cfg = stage_config(ImuConfig, PREINTEGRATE, path)
    bias_from_gt = cfg.preintegration_bias == "groundtruth"
    if bias_from_gt and not has_gt:
        raise InputError(ds.file("groundtruth"), "pipeline config asks for preintegration_bias: groundtruth, "
                                                 "but there is none")
    pre = out_dir / PREINTEGRATE.target

    def preintegrate(hooks):
        from vio_cli.pipeline.preintegrate import KeyframeSchedule, run_preintegrate
        try:
            return run_preintegrate(source, pre, imu_cfg, KeyframeSchedule(file=tracks),
                                    bias_from_groundtruth=bias_from_gt, hooks=hooks)
        except BaseException:
            backend = streaming.pop("backend", None)
            if backend is not None:  # it waits for these files: stop it
                backend.close()
            raise

    plan(PREINTEGRATE, path, {"keyframes": str(tracks), "bias": cfg.preintegration_bias}, preintegrate, tracks,
         preintegration_bias=cfg.preintegration_bias)

    # auto is decided by the optimize stage, from the IMU at the first keyframe (backend.init.auto): still ->
    # static, moving -> visual-inertial; the ground truth is used only when the config asks for it
    init = cfg.init
    path = _config_file(cfg_dir, cfg.optimize)
    opt_cfg = stage_config(OptimizeConfig, OPTIMIZE, path, f"init={init}")

    def optimize(hooks):
        from vio_cli.pipeline.optimize import run_optimize
        backend = streaming.pop("backend", None)
        run = None if backend is None else backend.finish(pre, tracks, hooks)
        return run if run is not None else run_optimize(source, pre, tracks, out_dir, opt_cfg, hooks=hooks)

    plan(OPTIMIZE, path, {"preintegrated": str(pre), "tracks": str(tracks), "init": init}, optimize, tracks,
         init=opt_cfg.init, imu_factor=opt_cfg.imu_factor)

    path = _config_file(cfg_dir, cfg.evaluate)
    eval_cfg = stage_config(EvaluateConfig, EVALUATE, path, f"align={cfg.align}")  # checked with or without
    if has_gt:
        evaluation = out_dir / EVALUATION_DIR

        def evaluate(hooks):
            from vio_cli.pipeline.evaluate import run_evaluate
            return run_evaluate([out_dir], source, evaluation, eval_cfg)

        plan(EVALUATE, path, {"estimate": str(out_dir), "out": str(evaluation), "align": cfg.align}, evaluate, tracks)
    return stages


def _stamp(out_dir: Path, stage: PlannedStage) -> Path:
    return out_dir / STAMP_DIR / f"{stage.name}.args"


def why_stale(out_dir: Path, stage: PlannedStage) -> str | None:
    """None when the stage's outputs are complete and newer than its inputs, else the reason."""
    missing = [p for p in stage.outputs if not p.is_file()]
    if missing:
        return f"{missing[0].name} missing"
    stamp = _stamp(out_dir, stage)
    if not stamp.is_file() or stamp.read_text() != json.dumps(stage.params):
        return "arguments changed"
    oldest_out = min(p.stat().st_mtime_ns for p in stage.outputs)
    for p in stage.inputs:
        if p.is_file() and p.stat().st_mtime_ns > oldest_out:
            return f"{p.name} is newer than its outputs"
    return None


def run_stage(stage: PlannedStage, hooks: Hooks) -> object:
    return stage.run(hooks)


def run_pipeline(dataset: Path, out_dir: Path, cfg: PipelineConfig, cfg_dir: Path | None,
                 execute: Callable[[PlannedStage, Hooks], object] = run_stage, from_stage: str | None = None,
                 use_dataset_tracks: bool = False, hooks: Hooks = SILENT,
                 announce: Callable[[str], None] = lambda s: None, source_options: dict | None = None,
                 stage_overrides: Mapping[str, Sequence[str]] | None = None) -> RunResult:
    """Run the stale stages in order; `execute(stage, hooks)` runs one (the library call by default)
    and returns its summary. `stage_overrides`: plan_stages'."""
    out_dir = Path(out_dir)
    if from_stage is not None and from_stage not in STAGE_NAMES:
        raise InputError(None, f"--from-stage must be one of {', '.join(STAGE_NAMES)}")
    stages = plan_stages(Path(dataset), out_dir, cfg, cfg_dir, use_dataset_tracks, source_options, stage_overrides)
    if Path(dataset).exists() and Path(dataset).is_dir():
        data_root = Path(dataset).resolve()
        out_abs = out_dir.resolve()
        if out_abs == data_root or data_root in out_abs.parents and "mav0" in out_abs.relative_to(data_root).parts:
            # the stages' outputs (tracks.csv, ...) would land among the recording's own files
            raise InputError(out_dir, f"is inside the dataset {dataset}; write the results elsewhere")
    # nothing is created before the first stage has written its outputs (they make the folder): a dataset
    # refused by the first stage leaves no empty OUT behind; a file in the way is refused now
    check_output_dir(out_dir)
    forced = False
    result = RunResult(out_dir)
    names = [s.name for s in stages]
    for name in STAGE_NAMES:
        if name not in names:
            why = "dataset has tracks.csv (--tracks)" if name == TRACK.name else "no ground truth in the dataset"
            result.outcomes.append(StageOutcome(name, "not applicable", why))
    # a stage's lines are said once it has run (a skipped stage's with the next stage that runs, or at the
    # end): a stage refusing its input prints its error line alone
    said_later: list[str] = []
    for stage in stages:
        forced = forced or stage.name == from_stage
        reason = f"--from-stage {from_stage}" if forced else why_stale(out_dir, stage)
        if reason is None:
            said_later.append(f"[dim]{stage.name}: up to date, skipped[/dim]")
            result.outcomes.append(StageOutcome(stage.name, "skipped", "outputs newer than inputs and config"))
            continue
        t0 = time.perf_counter()
        summary = execute(stage, hooks)
        atomic_write_text(_stamp(out_dir, stage), json.dumps(stage.params))
        for message in said_later:
            announce(message)
        said_later.clear()
        announce(f"[bold]{stage.name}[/bold]: ran ({reason})")
        described = summary.describe() if hasattr(summary, "describe") else ""
        if described:
            announce(f"{stage.name}: {described}")
        result.outcomes.append(StageOutcome(stage.name, "ran", reason, time.perf_counter() - t0, described))
    result.outcomes.sort(key=lambda o: STAGE_NAMES.index(o.name))
    metrics = out_dir / EVALUATE.target
    if metrics.is_file():
        result.metrics = read_metrics_json(metrics)
    for message in said_later:
        announce(message)
    return result
