"""Readers for EuRoC "ASL" folders: mav0/imu0, mav0/cam0, mav0/state_groundtruth_estimate0.

Conventions (as in the dataset): timestamps are integer nanoseconds; IMU rows are
t, wx, wy, wz, ax, ay, az in the IMU (body) frame; ground-truth quaternions are w first
and describe the body (= IMU) frame in the world; ``T_BS`` in a sensor.yaml is the
sensor's pose in the body frame (maps sensor coordinates to body coordinates).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vio_cli.geometry import so3
from vio_cli.geometry.quaternion import quat_wxyz_to_rotation, rotation_to_quat_wxyz
from vio_cli.io.csvtable import checked_unit_quaternions, read_numeric_table
from vio_cli.io.errors import InputError
from vio_cli.io.textfile import parse_yaml_mapping, read_input_text


@dataclass(frozen=True)
class ImuSamples:
    """Raw IMU samples: t_ns (N,) int64, gyro (N,3) rad/s, acc (N,3) m/s^2, body frame."""

    t_ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray

    def __len__(self) -> int:
        return len(self.t_ns)

    def slice_ns(self, t0_ns: int, t1_ns: int) -> "ImuSamples":
        k = (self.t_ns >= t0_ns) & (self.t_ns <= t1_ns)
        return ImuSamples(self.t_ns[k], self.gyro[k], self.acc[k])


@dataclass(frozen=True)
class ImuSensor:
    """imu0/sensor.yaml: continuous-time noise densities and random walks."""

    rate_hz: float
    gyro_noise_density: float  # rad / s / sqrt(Hz)
    gyro_random_walk: float  # rad / s^2 / sqrt(Hz)
    acc_noise_density: float  # m / s^2 / sqrt(Hz)
    acc_random_walk: float  # m / s^3 / sqrt(Hz)
    T_BS: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass(frozen=True)
class CameraSensor:
    """cam0/sensor.yaml: pinhole intrinsics, distortion, extrinsics T_BS, resolution."""

    resolution: tuple[int, int]  # width, height
    intrinsics: tuple[float, float, float, float]  # fu, fv, cu, cv
    distortion_model: str  # "radial-tangential" | "equidistant" | "none"
    distortion_coefficients: tuple[float, ...]
    T_BS: np.ndarray
    rate_hz: float
    camera_model: str = "pinhole"

    @property
    def K(self) -> np.ndarray:
        fu, fv, cu, cv = self.intrinsics
        return np.array([[fu, 0.0, cu], [0.0, fv, cv], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraFrames:
    """cam0/data.csv: image timestamps and file names (relative to cam0/data/)."""

    t_ns: np.ndarray
    filenames: tuple[str, ...]
    folder: Path


@dataclass(frozen=True)
class GroundTruth:
    """state_groundtruth_estimate0/data.csv: body pose, velocity and biases in the world."""

    t_ns: np.ndarray
    p: np.ndarray  # (N,3) position of the body in the world
    q_wxyz: np.ndarray  # (N,4) orientation R_WB, w first
    v: np.ndarray  # (N,3) world velocity
    bg: np.ndarray  # (N,3) gyroscope bias
    ba: np.ndarray  # (N,3) accelerometer bias

    @property
    def R(self) -> np.ndarray:
        return quat_wxyz_to_rotation(self.q_wxyz)

    def __len__(self) -> int:
        return len(self.t_ns)


def interpolate_groundtruth(gt: GroundTruth, t_ns) -> GroundTruth:
    """The ground truth at times t_ns (inside its span): position, velocity and biases linearly,
    rotation along the geodesic R_a Exp(s Log(R_a^T R_b)) between the neighbouring samples."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    a = np.clip(np.searchsorted(gt.t_ns, t_ns, side="right") - 1, 0, len(gt) - 2)
    # fractions from integer ns differences: float64 of absolute ns stamps would lose ~256 ns
    s = ((t_ns - gt.t_ns[a]).astype(float) / (gt.t_ns[a + 1] - gt.t_ns[a]).astype(float))[:, None]
    R = gt.R
    R_t = R[a] @ so3.exp(s * so3.log(np.einsum("nji,njk->nik", R[a], R[a + 1])))

    def lerp(x):
        return x[a] * (1.0 - s) + x[a + 1] * s

    return GroundTruth(t_ns=t_ns, p=lerp(gt.p), q_wxyz=rotation_to_quat_wxyz(R_t), v=lerp(gt.v),
                       bg=lerp(gt.bg), ba=lerp(gt.ba))


SENSOR_KEYS_IMU = ("gyroscope_noise_density", "gyroscope_random_walk", "accelerometer_noise_density",
                   "accelerometer_random_walk", "rate_hz")


def load_sensor_yaml(path: str | Path) -> dict:
    """Parse a EuRoC sensor.yaml (OpenCV's '%YAML:1.0' directive is not valid for PyYAML)."""
    text = read_input_text(path)
    # blank the directive rather than drop it, so YAML error line numbers match the file
    text = "\n".join("" if l.startswith("%YAML") else l for l in text.splitlines())
    doc = parse_yaml_mapping(text, path)
    if not doc:
        raise InputError(path, "expected a YAML mapping")
    return doc


def _number(doc: dict, key: str, path: Path, positive: bool = True) -> float:
    if key not in doc:
        raise InputError(path, f"missing key '{key}'")
    try:
        x = float(doc[key])
    except (TypeError, ValueError):
        raise InputError(path, f"key '{key}' is not a number: {doc[key]!r}") from None
    if not np.isfinite(x) or (positive and x <= 0):
        raise InputError(path, f"key '{key}' must be a positive finite number, got {doc[key]!r}")
    return x


def _matrix4(doc: dict, key: str, path: Path) -> np.ndarray:
    if key not in doc:
        raise InputError(path, f"missing key '{key}'")
    node = doc[key]
    data = node.get("data") if isinstance(node, dict) else node
    try:
        M = np.asarray(data, dtype=float).reshape(4, 4)
    except (TypeError, ValueError):
        raise InputError(path, f"key '{key}' must be a 4x4 matrix (16 numbers, row-major)") from None
    if not np.all(np.isfinite(M)):
        raise InputError(path, f"key '{key}' has non-finite entries")
    R = M[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-4 or np.linalg.det(R) < 0 or np.abs(M[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise InputError(path, f"key '{key}' is not a rigid transform")
    return M


def mav0(folder: str | Path) -> Path:
    """The mav0/ folder of a dataset given either the dataset root or mav0 itself."""
    folder = Path(folder)
    if not folder.exists():
        raise InputError(folder, "dataset folder not found")
    if (folder / "mav0").is_dir():
        return folder / "mav0"
    if folder.name == "mav0" and folder.is_dir():
        return folder
    raise InputError(folder, "not a EuRoC ASL folder (no mav0/ inside)")


def read_imu_sensor(dataset: str | Path) -> ImuSensor:
    path = mav0(dataset) / "imu0" / "sensor.yaml"
    doc = load_sensor_yaml(path)
    return ImuSensor(
        rate_hz=_number(doc, "rate_hz", path),
        gyro_noise_density=_number(doc, "gyroscope_noise_density", path),
        gyro_random_walk=_number(doc, "gyroscope_random_walk", path),
        acc_noise_density=_number(doc, "accelerometer_noise_density", path),
        acc_random_walk=_number(doc, "accelerometer_random_walk", path),
        T_BS=_matrix4(doc, "T_BS", path) if "T_BS" in doc else np.eye(4),
    )


def read_imu_csv(path: str | Path) -> ImuSamples:
    t, rest, _ = read_numeric_table(path, 7)
    return ImuSamples(t_ns=t, gyro=np.ascontiguousarray(rest[:, 0:3]), acc=np.ascontiguousarray(rest[:, 3:6]))


def read_imu(dataset: str | Path) -> ImuSamples:
    return read_imu_csv(mav0(dataset) / "imu0" / "data.csv")


_DISTORTIONS = {"radial-tangential": 4, "radtan": 4, "equidistant": 4, "none": 0, "pinhole": 0}


def read_camera_sensor(dataset: str | Path, camera: str = "cam0") -> CameraSensor:
    path = mav0(dataset) / camera / "sensor.yaml"
    doc = load_sensor_yaml(path)
    model = str(doc.get("camera_model", "pinhole"))
    if model != "pinhole":
        raise InputError(path, f"camera_model '{model}' is not supported (only 'pinhole')")
    try:
        intr = tuple(float(x) for x in doc["intrinsics"])
    except KeyError:
        raise InputError(path, "missing key 'intrinsics'") from None
    except (TypeError, ValueError):
        raise InputError(path, "key 'intrinsics' must be a list of 4 numbers [fu, fv, cu, cv]") from None
    if len(intr) != 4 or not all(np.isfinite(intr)) or intr[0] <= 0 or intr[1] <= 0:
        raise InputError(path, "key 'intrinsics' must be 4 finite numbers [fu, fv, cu, cv] with fu, fv > 0")
    try:
        res = tuple(int(x) for x in doc["resolution"])
    except KeyError:
        raise InputError(path, "missing key 'resolution'") from None
    except (TypeError, ValueError):
        raise InputError(path, "key 'resolution' must be [width, height]") from None
    if len(res) != 2 or min(res) <= 0:
        raise InputError(path, "key 'resolution' must be [width, height], positive")
    dmodel = str(doc.get("distortion_model", "none"))
    if dmodel not in _DISTORTIONS:
        raise InputError(path, f"key 'distortion_model': unknown model '{dmodel}' "
                               f"(radial-tangential, equidistant or none)")
    if dmodel == "radtan":
        dmodel = "radial-tangential"
    if dmodel == "pinhole":
        dmodel = "none"
    coeffs = doc.get("distortion_coefficients", [])
    try:
        coeffs = tuple(float(x) for x in (coeffs or []))
    except (TypeError, ValueError):
        raise InputError(path, "key 'distortion_coefficients' must be a list of numbers") from None
    if len(coeffs) != _DISTORTIONS[dmodel]:
        raise InputError(path, f"key 'distortion_coefficients': {dmodel} needs {_DISTORTIONS[dmodel]} values, "
                               f"got {len(coeffs)}")
    return CameraSensor(resolution=res, intrinsics=intr, distortion_model=dmodel,  # type: ignore[arg-type]
                        distortion_coefficients=coeffs, T_BS=_matrix4(doc, "T_BS", path),
                        rate_hz=_number(doc, "rate_hz", path) if "rate_hz" in doc else 20.0, camera_model=model)


def read_camera_frames(dataset: str | Path, camera: str = "cam0") -> CameraFrames:
    path = mav0(dataset) / camera / "data.csv"
    text = read_input_text(path)
    t, names, lines = [], [], []
    for n, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        fields = [f.strip() for f in s.split(",")]
        if len(fields) != 2:
            raise InputError(path, f"expected 2 columns (timestamp, filename), found {len(fields)}", line=n)
        try:
            t.append(int(fields[0]))
        except ValueError:
            raise InputError(path, f"column 1 is not an integer timestamp: {fields[0]!r}", line=n) from None
        if t[-1] <= (t[-2] if len(t) > 1 else -1):
            raise InputError(path, f"timestamp {t[-1]} is not after the previous one ({t[-2]})", line=n)
        names.append(fields[1])
        lines.append(n)
    if not t:
        raise InputError(path, "no data rows")
    return CameraFrames(t_ns=np.asarray(t, dtype=np.int64), filenames=tuple(names), folder=path.parent / "data")


GROUNDTRUTH_HEADER = ("#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
                      "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
                      "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
                      "b_a_RS_S_z [m s^-2]")


def read_groundtruth_csv(path: str | Path) -> GroundTruth:
    t, rest, lines = read_numeric_table(path, 17)
    q = checked_unit_quaternions(rest[:, 3:7], Path(path), lines)
    return GroundTruth(t_ns=t, p=rest[:, 0:3].copy(), q_wxyz=q, v=rest[:, 7:10].copy(),
                       bg=rest[:, 10:13].copy(), ba=rest[:, 13:16].copy())


def groundtruth_path(dataset: str | Path) -> Path:
    return mav0(dataset) / "state_groundtruth_estimate0" / "data.csv"


def read_groundtruth(dataset: str | Path) -> GroundTruth:
    return read_groundtruth_csv(groundtruth_path(dataset))


def format_groundtruth_csv(gt: GroundTruth) -> str:
    """The EuRoC ground-truth CSV text for `gt` (used by the simulator and optimizer outputs)."""
    rows = [GROUNDTRUTH_HEADER]
    vals = np.hstack([gt.p, gt.q_wxyz, gt.v, gt.bg, gt.ba])
    for t, row in zip(gt.t_ns, vals):
        rows.append(f"{int(t)}," + ",".join(f"{x:.9g}" for x in row))
    return "\n".join(rows) + "\n"
