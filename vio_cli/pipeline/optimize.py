"""The back-end stage on files (`vio optimize`, and `vio run`'s third stage).

Inputs: the dataset (its camera calibration: pinhole intrinsics and T_BS = T_BC, the camera in the
body frame; the parts the initialiser needs (backend.init: the IMU samples for static and auto, the
ground truth for groundtruth) and the IMU samples for --imu-factor gtsam: pipeline.stage_graph's
dataset_parts), the preintegrated intervals (.npz of `vio preintegrate`; its keyframes, noise densities
and gravity are used) and tracks.csv (undistorted pixels at those keyframes). Outputs: the files of
vio_cli.io.optimize_outputs, renamed into place together.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.init import initial_state, needs
from vio_cli.backend.init.context import InitContext
from vio_cli.backend.init.state import initialisation_errors
from vio_cli.backend.optimize import optimize
from vio_cli.backend.problem import BackendProblem, keyframe_times, starting_at
from vio_cli.data import OptimizeResult
from vio_cli.imu.noise import ImuNoise
from vio_cli.io.atomic import check_output_dir, dataset_files, refuse_writing_over_inputs
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import InputError, collect_input_warnings
from vio_cli.io.optimize_outputs import OUTPUT_FILES, SMOOTHED_COVARIANCE_FILE, write_optimize_outputs
from vio_cli.io.preintegrated import load_preintegrated
from vio_cli.io.provenance import sha256_file, versions
from vio_cli.io.tracks import read_tracks
from vio_cli.pipeline.hooks import SILENT, Hooks
from vio_cli.pipeline.stage_graph import OPTIMIZE, dataset_parts

# run.yaml's inputs_sha256 key of a dataset part the stage reads (else the part's name)
CHECKSUM_KEYS = {"camera_sensor": "cam0_sensor", "imu": "imu0"}


def load_problem(dataset: str | Path, preintegrated: str | Path, tracks: str | Path,
                 cfg: OptimizeConfig, hooks: Hooks = SILENT) -> tuple[BackendProblem, dict[str, Path]]:
    """The BackendProblem and the input files it was read from (for checksums): the dataset parts of
    pipeline.stage_graph's dataset_parts (those the initialiser cfg.init declares it needs among them). The
    initial state (backend.init; auto: static or visual-inertial from the IMU at the first keyframe)
    records what was asked for, what was used and why, and how long it took. Where the initialiser
    started later (visual-inertial: the first keyframe of the window it accepted) the problem starts
    there (the keyframes before it are left out)."""
    ds = open_dataset(dataset)
    pre = load_preintegrated(preintegrated)
    kf_t = keyframe_times(pre, str(preintegrated))
    trk = read_tracks(tracks)
    if len(trk) == 0:
        raise InputError(tracks, "no observations")
    if not cfg.imu_only:
        _, seen = np.unique(trk.feature_id, return_counts=True)
        if not np.any(seen >= 2):
            where = (f"all {len(trk)} observations are at one keyframe" if len(np.unique(trk.t_ns)) == 1
                     else f"each of its {len(seen)} features is seen at one keyframe only")
            raise InputError(tracks, f"{where}: no vision factor, the estimate would be IMU-only "
                                     f"(--imu-only for that)")
    camera = ds.camera_sensor()
    check_tracks_in_image(trk, camera, tracks)
    parts = dataset_parts(OPTIMIZE, init=cfg.init, imu_factor=cfg.imu_factor)
    inputs = {"preintegrated": Path(preintegrated), "tracks": Path(tracks),
              **{CHECKSUM_KEYS.get(part, part): ds.file(part) for part in parts}}
    imu = ds.imu() if "imu" in parts else None  # read once: for the initialiser and the GTSAM IMU factor
    initial = initial_state(InitContext(dataset=ds, t_ns=int(kf_t[0]), pre=pre, tracks=trk, camera=camera, cfg=cfg,
                                        imu=imu, tracks_path=tracks, warn=hooks.warn))
    pre, trk = starting_at(pre, trk, initial.start_keyframe)
    problem = BackendProblem(pre=pre, tracks=trk, camera=camera, noise=ImuNoise.from_array(pre.noise),
                             initial=initial, imu=imu, pre_path=str(preintegrated), tracks_path=str(tracks))
    return problem, inputs


def check_tracks_in_image(trk, camera, path: str | Path) -> None:
    """Warn about observations more than an image size outside cam0's image: not pixels of this camera
    (another resolution's or normalised coordinates?). Undistorted fisheye pixels may leave the image, by
    less (tan of the off-axis angle)."""
    from vio_cli.io.errors import warn_input

    w, h = camera.resolution
    u, v = trk.uv[:, 0], trk.uv[:, 1]
    far = (u < -w) | (u > 2 * w) | (v < -h) | (v > 2 * h)
    if far.any():
        k = int(np.argmax(far))
        warn_input(path, f"{int(far.sum())} of {len(trk)} observations lie more than an image size outside cam0's "
                         f"{w}x{h} image (the first at u = {u[k]:.6g}, v = {v[k]:.6g}): pixels of another camera?")


def warn_recovered(health: dict, hooks: Hooks) -> None:
    """One warning line when the health check failed during the run or on the final estimate and the back
    end repaired it, or when the final estimate's IMU factors exceed their noise model at the optimum
    (optimize raises where it found the estimate wrong): the estimate was wrong for a while, or is
    not vouched for where the IMU was noisier than its model."""
    events = health.get("events", [])
    final = health.get("final_repair")
    if not events and final is None:
        return
    parts = []
    if events:
        first = events[0]
        parts.append(f"the health check failed at {len(events)} update(s), {health['repaired']} repaired; first at "
                     f"keyframe {first['keyframe']} (t = {first['t_ns']} ns): {first['failed'][0]}")
    if "final_warning" in health:
        parts.append(f"the final estimate is not vouched for: {health['final_warning']}")
    elif final is not None:
        parts.append(f"the final estimate failed its test ({final['failed']}) and passes after a repair "
                     f"({', '.join(final['actions'])})")
    else:
        parts.append("the final estimate passes")
    hooks.warn("; ".join(parts) + " (run.yaml: health)")


def run_info(dataset: str | Path, cfg: OptimizeConfig, problem: BackendProblem, inputs: dict[str, Path],
             res: OptimizeResult, warnings: list[str] = ()) -> dict:
    """The contents of run.yaml: the config, versions, checksums of the inputs, the first state, counts."""
    init = problem.initial
    initial_state = {"requested": init.requested, "source": init.source, "reason": init.reason,
                     "t_ns": init.t_ns, "start_keyframe": init.start_keyframe,
                     "still_from_ns": init.still_from_ns, "still_to_ns": init.still_to_ns,
                     "R_WB": [[float(x) for x in row] for row in init.R],
                     "gravity_body": [float(x) for x in init.R.T @ np.asarray(problem.pre.gravity, float)],
                     "velocity": [float(x) for x in init.v],
                     "bias_gyro": [float(x) for x in init.bias_gyro],
                     "bias_acc": [float(x) for x in init.bias_acc]}
    if init.details:
        # without the initialiser's computing time: wall-clock times are timing.csv's (initialisation_s, the
        # same measure for every kind), so that a re-run writes run.yaml byte for byte
        initial_state.update({k: v for k, v in init.details.items() if k != "seconds"})
    ds = open_dataset(dataset)
    if "groundtruth" not in needs(init.source) and ds.has_groundtruth():  # (a state from it: nothing to compare)
        errors = initialisation_errors(init, ds.groundtruth(), problem.camera.T_BS)
        if errors is not None:
            initial_state["errors_vs_groundtruth"] = errors
    return {
        "command": "vio optimize",
        "dataset": str(dataset),
        "config": asdict(cfg),
        "versions": versions(),
        "inputs_sha256": {k: sha256_file(p) for k, p in inputs.items()},
        "initial_state": initial_state,
        "keyframes": int(len(res.t_ns)),
        "observations": int(len(problem.tracks)),
        "smart_factors": int(res.stats.get("smart_factors", 0)),
        "still_keyframes": int(res.stats.get("still_keyframes", 0)),  # given no-motion factors
        # features seen again under their id after a gap, one factor each in the final estimate (rejoin_at_end)
        "rejoined_tracks": int(res.stats.get("rejoined_tracks", 0)),
        # where CHOLESKY met an indeterminate system and iSAM2 went on with QR (null: it did not)
        "qr_from_keyframe": res.stats.get("fell_back_to_qr_at"),
        "health": res.health,
        "covariance": {"covariance.csv": "marginal of each keyframe's pose when it was the newest (real-time), "
                                         "belonging to trajectory_newest.tum; tangent [rot, trans], body frame",
                       "covariance_smoothed.csv": "final smoothed marginals, belonging to trajectory.tum"},
        "warnings": list(warnings),  # suspicious inputs (vio_cli.io.errors.InputWarning), one line each
    }


@dataclass(frozen=True)
class OptimizeRun:
    result: OptimizeResult
    run_info: dict
    out_dir: Path
    solver: str
    imu_factor: str
    initialisation_s: float  # wall-clock time of the --init (timing.csv's initialisation_s)
    streamed: str = ""  # `vio run` streaming keyframes into the back end (pipeline.stream): how it went

    def describe(self) -> str:
        init = self.run_info["initial_state"]
        start = f" from keyframe {init['start_keyframe']}" if init.get("start_keyframe") else ""
        chosen = f" ({init['requested']}: {init['reason']})" if init.get("requested") != init["source"] else ""
        return (f"init {init['source']}{start} in {self.initialisation_s:.1f} s{chosen}; "
                f"{len(self.result.t_ns)} keyframes, {self.run_info['smart_factors']} vision factors"
                + (f" ({self.run_info['rejoined_tracks']} features seen again joined in the final estimate)"
                   if self.run_info.get("rejoined_tracks") else "") + ", "
                f"median update {np.median(self.result.timing_update_ms):.2f} ms ({self.solver}, imu factor "
                f"{self.imu_factor}) -> {self.out_dir}" + (f"; {self.streamed}" if self.streamed else ""))


def run_optimize(dataset: str | Path, preintegrated: str | Path, tracks: str | Path, out_dir: str | Path,
                 cfg: OptimizeConfig, hooks: Hooks = SILENT, streamed=None) -> OptimizeRun:
    """Estimate every keyframe state of DATASET and write the output folder (all files or none).
    BackendError (a NumericalError, exit 3) on a numerical failure. `streamed`: the estimate `vio run`
    built while the front end ran (pipeline.stream.StreamedEstimate), used where the files hold what it was
    given."""
    check_output_dir(out_dir)  # fail before the optimisation, not after it
    refuse_writing_over_inputs([Path(out_dir) / name for name in (*OUTPUT_FILES, SMOOTHED_COVARIANCE_FILE)],
                               [preintegrated, tracks, *dataset_files(open_dataset(dataset))])
    with collect_input_warnings() as warnings:
        problem, inputs = load_problem(dataset, preintegrated, tracks, cfg, hooks)
        ds = open_dataset(dataset)
        if problem.imu is None and ds.file("imu").exists():  # (read, and warned about, when the init used it)
            try:
                ds.imu()  # what the estimate rests on: its warnings (gaps, a wrong declared rate) go into run.yaml
            except InputError:
                pass  # the preintegration read it: the .npz is what is used here
    started = None

    def progress(i: int, n: int) -> None:
        nonlocal started
        if started is None:  # from the first keyframe: loading is not optimising
            started = time.perf_counter()
        hooks.progress("optimize", i, n, f"{i / max(time.perf_counter() - started, 1e-9):.1f} kf/s")

    res = streamed.result_for(problem) if streamed is not None else None
    how = ""
    if streamed is not None:
        how = ("estimated beside the front end" if res is not None else
               f"estimated again from the files ({streamed.given_up})")
    if res is None:
        res = optimize(problem, cfg, progress)
    warn_recovered(res.health, hooks)
    if not cfg.imu_only and res.stats.get("smart_factors", 0) == 0:
        raise InputError(tracks, "no track made a vision factor (too little parallax or too short): the estimate "
                                 "would be IMU-only (--imu-only for that)")
    info = run_info(dataset, cfg, problem, inputs, res, warnings)
    write_optimize_outputs(out_dir, res, info, smoothed_covariance=cfg.output.smoothed_covariance,
                           initialisation_s=problem.initial.seconds)
    return OptimizeRun(res, info, Path(out_dir), cfg.solver, cfg.imu_factor, problem.initial.seconds, how)
