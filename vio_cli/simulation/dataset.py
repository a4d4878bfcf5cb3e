"""A simulated dataset in memory (`simulate_dataset`, `simulate_from_recording`) and on disk
(`write_dataset`: an ASL folder laid out exactly like a EuRoC recording, plus tracks.csv and
landmarks.csv at its root).

    OUT/mav0/imu0/{data.csv,sensor.yaml}
    OUT/mav0/cam0/{data.csv,sensor.yaml}        [+ data/<t_ns>.png with rendering]
    OUT/mav0/state_groundtruth_estimate0/data.csv   (IMU rate, true biases)
    OUT/tracks.csv  OUT/landmarks.csv  OUT/simulation.yaml (the resolved config and seed)

The folder is built beside OUT under a temporary name and renamed onto OUT at the end, so a
failed or interrupted run leaves no half-written dataset.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from vio_cli.geometry.quaternion import rotation_to_quat_wxyz
from vio_cli.io.atomic import ensure_output_dir, atomic_output, atomic_write_text
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import (CameraSensor, GroundTruth, ImuSamples, ImuSensor, format_groundtruth_csv, interpolate_groundtruth,
                              groundtruth_path, mav0, read_groundtruth, read_imu, read_imu_sensor)
from vio_cli.io.tracks import Tracks, format_tracks
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.imu_model import ImuStreams, simulate_imu
from vio_cli.simulation.scenario import (Timeline, camera_clock, make_timeline, require_enough_visible,
                                         room_and_landmarks, select_observations, visible_landmarks)
from vio_cli.simulation.scene import CameraModel, Room, make_landmarks
from vio_cli.simulation.trajectory import build_trajectory

# progress(stage, done, total)
Progress = Callable[[str, int, int], None]

IMU_HEADER = ("#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
              "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]")
CAMERA_HEADER = "#timestamp [ns],filename"
LANDMARKS_HEADER = "id,x,y,z"


@dataclass(frozen=True)
class SimulatedDataset:
    config: SimulationConfig
    seed: int
    imu: ImuSamples
    imu_sensor: ImuSensor
    groundtruth: GroundTruth  # at the IMU times
    camera_sensor: CameraSensor
    camera: CameraModel
    room: Room
    landmarks: np.ndarray  # (L,3) world; the landmark id is the row index
    frame_t_ns: np.ndarray  # camera frames (cam0/data.csv)
    frame_R_WB: np.ndarray  # (F,3,3) true body orientation at the frames
    frame_p_WB: np.ndarray  # (F,3)
    keyframe_index: np.ndarray  # indices into the frames
    tracks: Tracks
    source: Path | None = None  # --from: the recording whose imu0 and ground truth are kept

    @property
    def keyframe_t_ns(self) -> np.ndarray:
        return self.frame_t_ns[self.keyframe_index]

    def camera_pose(self, frame: int) -> np.ndarray:
        """T_WC (4x4) of camera frame `frame`."""
        R, p = self.camera.camera_pose(self.frame_R_WB[frame], self.frame_p_WB[frame])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        return T


def _streams(seed: int) -> tuple[ImuStreams, np.random.Generator, np.random.Generator]:
    """Independent generators from one seed: IMU noise sources, pixel noise, observation selection."""
    children = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(6)]
    return ImuStreams(*children[:4]), children[4], children[5]


def _observe(config: SimulationConfig, camera: CameraModel, R_WB, p_WB, landmarks, keyframe_t_s,
             keyframe_t_ns, pixel_rng, select_rng) -> Tracks:
    cam = config.camera
    visible, uv = visible_landmarks(camera, R_WB, p_WB, landmarks, cam.min_depth, cam.border_margin_px)
    require_enough_visible(visible, cam.max_observations_per_frame, keyframe_t_s)
    chosen = select_observations(visible, uv, cam.max_observations_per_frame, select_rng,
                                 cam.new_feature_selection)
    k, l = np.nonzero(chosen)  # row-major: sorted by keyframe, then landmark id
    obs = uv[k, l]
    if cam.pixel_noise:
        obs = obs + pixel_rng.standard_normal(obs.shape) * cam.pixel_noise_sigma
    return Tracks(t_ns=keyframe_t_ns[k].astype(np.int64), feature_id=l.astype(np.int64), uv=obs)


def _camera_sensor(config: SimulationConfig, camera: CameraModel) -> CameraSensor:
    return CameraSensor(resolution=(camera.width, camera.height), intrinsics=(camera.fu, camera.fv, camera.cu,
                                                                             camera.cv),
                        distortion_model="radial-tangential",
                        distortion_coefficients=tuple(float(x) for x in camera.distortion),
                        T_BS=camera.T_BC, rate_hz=float(config.camera.rate_hz))


def simulate_dataset(config: SimulationConfig, seed: int = 0, progress: Progress | None = None) -> SimulatedDataset:
    """The analytic scenario of `config` with the noise realisation `seed` (bit-for-bit reproducible)."""
    config.validate()
    traj = build_trajectory(config.trajectory)
    start = config.start_time_ns
    timeline: Timeline = make_timeline(config, start, start + int(round(traj.duration_s * 1e9)))
    imu_streams, pixel_rng, select_rng = _streams(seed)
    if progress:
        progress("imu", 0, 2)
    dt = int(round(1e9 / config.imu.rate_hz)) * 1e-9
    kin = traj.kinematics(timeline.seconds(timeline.imu_t_ns))
    gyro, acc, bg, ba = simulate_imu(kin, config.imu, dt, imu_streams)
    gt = GroundTruth(t_ns=timeline.imu_t_ns, p=kin.p, q_wxyz=rotation_to_quat_wxyz(kin.R), v=kin.v, bg=bg, ba=ba)
    if progress:
        progress("imu", 1, 2)
    room, landmarks = room_and_landmarks(config)
    camera = CameraModel.from_config(config.camera)
    frame_R, frame_p = traj.pose(timeline.seconds(timeline.frame_t_ns))
    kf = timeline.keyframe_index
    tracks = _observe(config, camera, frame_R[kf], frame_p[kf], landmarks, timeline.seconds(timeline.keyframe_t_ns),
                      timeline.keyframe_t_ns, pixel_rng, select_rng)
    if progress:
        progress("imu", 2, 2)
    imu_cfg = config.imu
    return SimulatedDataset(
        config=config, seed=seed,
        imu=ImuSamples(t_ns=timeline.imu_t_ns, gyro=gyro, acc=acc),
        imu_sensor=ImuSensor(rate_hz=imu_cfg.rate_hz, gyro_noise_density=imu_cfg.gyro_noise_density,
                             gyro_random_walk=imu_cfg.gyro_random_walk, acc_noise_density=imu_cfg.acc_noise_density,
                             acc_random_walk=imu_cfg.acc_random_walk),
        groundtruth=gt, camera_sensor=_camera_sensor(config, camera), camera=camera, room=room,
        landmarks=landmarks, frame_t_ns=timeline.frame_t_ns, frame_R_WB=frame_R, frame_p_WB=frame_p,
        keyframe_index=kf, tracks=tracks)


def interpolate_groundtruth_pose(gt: GroundTruth, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_WB, p_WB) at t_ns (vio_cli.io.euroc.interpolate_groundtruth)."""
    at = interpolate_groundtruth(gt, t_ns)
    return at.R, at.p


def simulate_from_recording(dataset: str | Path, config: SimulationConfig, seed: int = 0,
                            progress: Progress | None = None) -> SimulatedDataset:
    """Keep a real recording's IMU and ground truth; synthesise landmarks on the walls (and floor and
    ceiling) of a box around the true trajectory and the tracks along it (issue 4, Must show 3)."""
    for name in ("camera", "room", "render", "from_recording"):
        try:
            getattr(config, name).validate()
        except ValueError as exc:
            raise ValueError(f"{name}.{exc.args[0]}", exc.args[1]) from None
    dataset = Path(dataset)
    imu, imu_sensor, gt = read_imu(dataset), read_imu_sensor(dataset), read_groundtruth(dataset)
    if progress:
        progress("imu", 0, 2)
    fr = config.from_recording
    first, last = max(int(imu.t_ns[0]), int(gt.t_ns[0])), min(int(imu.t_ns[-1]), int(gt.t_ns[-1]))
    if last <= first:
        raise InputError(groundtruth_path(dataset), "the ground truth does not overlap the IMU samples")
    imu_dt_ns = int(np.median(np.diff(imu.t_ns)))
    clock = camera_clock(config, first, last, imu_dt_ns)
    frame_t = clock["frame_t_ns"]
    if len(clock["keyframe_index"]) < 2:
        raise InputError(dataset, "the recording is too short for two keyframes")
    lo, hi = gt.p.min(axis=0), gt.p.max(axis=0)
    room = Room(lo=np.array([lo[0] - fr.wall_margin, lo[1] - fr.wall_margin, lo[2] - fr.floor_margin]),
                hi=np.array([hi[0] + fr.wall_margin, hi[1] + fr.wall_margin, hi[2] + fr.ceiling_margin]))
    rng = np.random.default_rng(np.random.SeedSequence([config.room.landmark_seed, 0x4C4D]))
    landmarks = make_landmarks(room, config.room.wall_landmark_density, fr.floor_ceiling_landmark_density, rng)
    camera = CameraModel.from_config(config.camera, T_BC=fr.T_BC)
    frame_R, frame_p = interpolate_groundtruth_pose(gt, frame_t)
    kf = clock["keyframe_index"]
    _, pixel_rng, select_rng = _streams(seed)
    kf_t = frame_t[kf]
    tracks = _observe(config, camera, frame_R[kf], frame_p[kf], landmarks, (kf_t - first) * 1e-9, kf_t,
                      pixel_rng, select_rng)
    if progress:
        progress("imu", 2, 2)
    return SimulatedDataset(config=config, seed=seed, imu=imu, imu_sensor=imu_sensor, groundtruth=gt,
                            camera_sensor=_camera_sensor(config, camera), camera=camera, room=room,
                            landmarks=landmarks, frame_t_ns=frame_t, frame_R_WB=frame_R, frame_p_WB=frame_p,
                            keyframe_index=kf, tracks=tracks, source=dataset)


# ----------------------------------------------------------------------------------------------- writing

def _matrix_yaml(T: np.ndarray) -> str:
    rows = [", ".join(repr(float(x)) for x in row) for row in np.asarray(T)]
    return "  cols: 4\n  rows: 4\n  data: [" + ",\n         ".join(rows) + "]\n"


def format_imu_sensor_yaml(sensor: ImuSensor) -> str:
    return ("%YAML:1.0\n"
            "sensor_type: imu\n"
            "comment: simulated IMU (vio simulate; paper Sec. VIII-A)\n\n"
            "# Sensor extrinsics wrt. the body-frame.\n"
            "T_BS:\n" + _matrix_yaml(np.eye(4)) +
            f"rate_hz: {sensor.rate_hz:g}\n\n"
            "# inertial sensor noise model parameters (static)\n"
            f"gyroscope_noise_density: {sensor.gyro_noise_density!r}     # [ rad / s / sqrt(Hz) ]\n"
            f"gyroscope_random_walk: {sensor.gyro_random_walk!r}       # [ rad / s^2 / sqrt(Hz) ]\n"
            f"accelerometer_noise_density: {sensor.acc_noise_density!r}  # [ m / s^2 / sqrt(Hz) ]\n"
            f"accelerometer_random_walk: {sensor.acc_random_walk!r}    # [ m / s^3 / sqrt(Hz) ]\n")


def format_camera_sensor_yaml(cam: CameraSensor) -> str:
    w, h = cam.resolution
    return ("%YAML:1.0\n"
            "sensor_type: camera\n"
            "comment: simulated camera (vio simulate)\n\n"
            "# Sensor extrinsics wrt. the body-frame.\n"
            "T_BS:\n" + _matrix_yaml(cam.T_BS) +
            f"\nrate_hz: {cam.rate_hz:g}\n"
            f"resolution: [{w}, {h}]\n"
            "camera_model: pinhole\n"
            f"intrinsics: [{', '.join(repr(float(x)) for x in cam.intrinsics)}] #fu, fv, cu, cv\n"
            f"distortion_model: {cam.distortion_model}\n"
            f"distortion_coefficients: [{', '.join(repr(float(x)) for x in cam.distortion_coefficients)}]\n")


def format_imu_csv(imu: ImuSamples) -> str:
    vals = np.hstack([imu.gyro, imu.acc])
    lines = [IMU_HEADER] + [f"{int(t)}," + ",".join(f"{x:.12g}" for x in row) for t, row in zip(imu.t_ns, vals)]
    return "\n".join(lines) + "\n"


def format_landmarks_csv(landmarks: np.ndarray) -> str:
    lines = [LANDMARKS_HEADER] + [f"{i},{x:.9f},{y:.9f},{z:.9f}" for i, (x, y, z) in enumerate(landmarks)]
    return "\n".join(lines) + "\n"


def _plain(obj):
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def format_run_yaml(ds: SimulatedDataset) -> str:
    doc = {"seed": ds.seed, "source": None if ds.source is None else str(ds.source),
           "room": {"lo": [float(x) for x in ds.room.lo], "hi": [float(x) for x in ds.room.hi]},
           "config": _plain(dataclasses.asdict(ds.config))}
    return "# written by vio simulate: the resolved configuration of this dataset\n" + yaml.safe_dump(
        doc, sort_keys=False)


def load_simulated(folder: str | Path) -> SimulatedDataset:
    """The SimulatedDataset behind a folder written by `vio simulate`, rebuilt from its simulation.yaml
    (the simulation is deterministic, so this reproduces it exactly: poses of every camera frame, the room,
    the landmarks; e.g. for ground-truth checks of a front end run on the folder's images)."""
    from vio_cli.config import ConfigError, config_from_dict

    path = Path(folder) / "simulation.yaml"
    if not path.is_file():
        raise InputError(path, "file not found (not a folder written by vio simulate)")
    try:
        doc = yaml.safe_load(path.read_text())
        config = config_from_dict(SimulationConfig, doc["config"], str(path))
        seed, source = int(doc["seed"]), doc.get("source")
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise InputError(path, f"not a vio simulate record: {exc}") from None
    if source is None:
        return simulate_dataset(config, seed)
    return simulate_from_recording(source, config, seed)


def _copy_file(src: Path, dst: Path) -> None:
    with atomic_output(dst) as tmp:
        shutil.copyfile(src, tmp)


@contextlib.contextmanager
def _staged_folder(out_dir: Path):
    """Build the dataset in a temporary sibling folder, then swap it in for `out_dir`."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(out_dir, "output exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not (out_dir / "mav0").is_dir():
        raise InputError(out_dir, "output folder is not empty and holds no earlier dataset (mav0/); "
                                  "refusing to replace it")
    ensure_output_dir(out_dir.parent)
    stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        yield stage
        old = None
        if out_dir.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=out_dir.parent))
            os.replace(out_dir, old / "x")
        os.replace(stage, out_dir)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def write_dataset(ds: SimulatedDataset, out_dir: str | Path, progress: Progress | None = None) -> Path:
    """Write `ds` as an ASL folder at out_dir (replacing an earlier dataset there); with
    config.render.enabled, also the rendered grayscale PNGs of every camera frame."""
    out_dir = Path(out_dir)
    with _staged_folder(out_dir) as stage:
        m = stage / "mav0"
        if ds.source is not None:  # --from: the recording's IMU and ground truth, byte for byte
            src = mav0(ds.source)
            _copy_file(src / "imu0" / "data.csv", m / "imu0" / "data.csv")
            _copy_file(src / "imu0" / "sensor.yaml", m / "imu0" / "sensor.yaml")
            _copy_file(groundtruth_path(ds.source), m / "state_groundtruth_estimate0" / "data.csv")
        else:
            atomic_write_text(m / "imu0" / "data.csv", format_imu_csv(ds.imu))
            atomic_write_text(m / "imu0" / "sensor.yaml", format_imu_sensor_yaml(ds.imu_sensor))
            atomic_write_text(m / "state_groundtruth_estimate0" / "data.csv", format_groundtruth_csv(ds.groundtruth))
        atomic_write_text(m / "cam0" / "sensor.yaml", format_camera_sensor_yaml(ds.camera_sensor))
        names = [f"{int(t)}.png" for t in ds.frame_t_ns]
        atomic_write_text(m / "cam0" / "data.csv",
                          "\n".join([CAMERA_HEADER] + [f"{int(t)},{n}" for t, n in zip(ds.frame_t_ns, names)]) + "\n")
        atomic_write_text(stage / "tracks.csv", format_tracks(ds.tracks))
        atomic_write_text(stage / "landmarks.csv", format_landmarks_csv(ds.landmarks))
        atomic_write_text(stage / "simulation.yaml", format_run_yaml(ds))
        if ds.config.render.enabled:
            from vio_cli.simulation.render import write_rendered_frames

            write_rendered_frames(ds, m / "cam0" / "data", names, progress=progress)
    return out_dir
