"""`vio optimize` as one library call: read the inputs, pick the first state, run the back end.

Inputs: DATASET (cam0/sensor.yaml: pinhole intrinsics and T_BS = T_BC, the camera in the body
frame; imu0/data.csv for --imu-factor gtsam and --init static; the ground truth for --init
groundtruth), the preintegrated intervals (.npz of `vio preintegrate`; its keyframes, noise
densities and gravity are used) and tracks.csv (undistorted pixels at those keyframes).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.initialisation import groundtruth_state, static_state
from vio_cli.backend.outputs import sha256_file, versions
from vio_cli.backend.smoother import BackendProblem, OptimizeResult, keyframe_times, optimize
from vio_cli.imu.noise import ImuNoise
from vio_cli.imu.preintegrated import load_preintegrated
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import groundtruth_path, mav0, read_camera_sensor, read_groundtruth, read_imu
from vio_cli.io.tracks import read_tracks


def load_problem(dataset: str | Path, preintegrated: str | Path, tracks: str | Path,
                 cfg: OptimizeConfig) -> tuple[BackendProblem, dict[str, Path]]:
    """The BackendProblem and the input files it was read from (for checksums)."""
    root = mav0(dataset)
    pre = load_preintegrated(preintegrated)
    kf_t = keyframe_times(pre, str(preintegrated))
    trk = read_tracks(tracks)
    if len(trk) == 0:
        raise InputError(tracks, "no observations")
    camera = read_camera_sensor(dataset)
    inputs = {"preintegrated": Path(preintegrated), "tracks": Path(tracks),
              "cam0_sensor": root / "cam0" / "sensor.yaml"}
    n = pre.noise
    noise = ImuNoise(gyro_noise_density=float(n[0]), acc_noise_density=float(n[1]),
                     gyro_random_walk=float(n[2]), acc_random_walk=float(n[3]))
    imu = None
    if cfg.imu_factor == "gtsam" or cfg.init == "static":
        imu = read_imu(dataset)
        inputs["imu0"] = root / "imu0" / "data.csv"
    if cfg.init == "groundtruth":
        gt_file = groundtruth_path(dataset)
        if not gt_file.is_file():
            raise InputError(gt_file, "--init groundtruth needs the dataset's ground truth (file not found); "
                                      "use --init static for a recording that starts still")
        initial = groundtruth_state(read_groundtruth(dataset), int(kf_t[0]), gt_file)
        inputs["groundtruth"] = gt_file
    else:
        initial = static_state(imu, int(kf_t[0]), cfg.static_init, root / "imu0" / "data.csv")
    problem = BackendProblem(pre=pre, tracks=trk, camera=camera, noise=noise, initial=initial, imu=imu,
                             pre_path=str(preintegrated), tracks_path=str(tracks))
    return problem, inputs


def optimize_dataset(dataset: str | Path, preintegrated: str | Path, tracks: str | Path, cfg: OptimizeConfig,
                     progress=None) -> tuple[OptimizeResult, dict]:
    """Run the back end on files; returns the result and the run.yaml contents."""
    problem, inputs = load_problem(dataset, preintegrated, tracks, cfg)
    res = optimize(problem, cfg, progress)
    init = problem.initial
    run_info = {
        "command": "vio optimize",
        "dataset": str(dataset),
        "config": asdict(cfg),
        "versions": versions(),
        "inputs_sha256": {k: sha256_file(p) for k, p in inputs.items()},
        "initial_state": {"source": init.source, "t_ns": init.t_ns, "still_from_ns": init.still_from_ns,
                          "still_to_ns": init.still_to_ns,
                          "bias_gyro": [float(x) for x in init.bias_gyro],
                          "bias_acc": [float(x) for x in init.bias_acc]},
        "keyframes": int(len(res.t_ns)),
        "observations": int(len(problem.tracks)),
        "smart_factors": int(res.stats.get("smart_factors", 0)),
        "covariance": {"covariance.csv": "marginal of each keyframe's pose when it was the newest (real-time), "
                                         "belonging to trajectory_newest.tum; tangent [rot, trans], body frame",
                       "covariance_smoothed.csv": "final smoothed marginals, belonging to trajectory.tum"},
        "median_update_ms": float(sorted(res.timing_update_ms)[len(res.timing_update_ms) // 2]),
    }
    return res, run_info
