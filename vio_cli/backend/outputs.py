"""The files `vio optimize` writes to OUTDIR (all renamed into place together, see write_outputs).

trajectory.tum           keyframe body (IMU) poses T_WB, TUM format: t[s] tx ty tz qx qy qz qw,
                         the final (smoothed) estimate
states.csv               EuRoC ground-truth columns: timestamp_ns, p, q (w first), v, bg, ba (smoothed)
covariance.csv           `# timestamp_ns, c00..c55`, then per keyframe the 36 row-major entries of the
                         6x6 marginal covariance of the pose, tangent [rotation, translation] in the
                         body frame (GTSAM Pose3 right perturbation, as the NEES of eq. 56-57 needs),
                         when that keyframe was the newest (the real-time estimate's covariance)
trajectory_newest.tum    the pose estimates that covariance.csv belongs to: each keyframe's estimate
                         right after the update that added it (`vio evaluate` pairs the two for NEES)
covariance_smoothed.csv  (output.smoothed_covariance) the final smoothed marginals, same format,
                         belonging to trajectory.tum
timing.csv               `keyframe,timestamp_ns,num_factors,update_ms` per solver update
run.yaml                 config, versions, sha256 of the inputs, counts
"""

from __future__ import annotations

import hashlib
import importlib.metadata
from pathlib import Path

import numpy as np
import yaml

from vio_cli.backend.smoother import OptimizeResult
from vio_cli.geometry.quaternion import rotation_to_quat_wxyz
from vio_cli.io.atomic import atomic_write_texts, ensure_output_dir
from vio_cli.io.euroc import GroundTruth, format_groundtruth_csv
from vio_cli.io.tum import format_tum

OUTPUT_FILES = ("trajectory.tum", "states.csv", "covariance.csv", "trajectory_newest.tum", "timing.csv", "run.yaml")
SMOOTHED_COVARIANCE_FILE = "covariance_smoothed.csv"
COVARIANCE_HEADER = "# timestamp_ns, " + ", ".join(f"c{r}{c}" for r in range(6) for c in range(6))
TIMING_HEADER = "keyframe,timestamp_ns,num_factors,update_ms"


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def versions() -> dict:
    out = {}
    for name in ("vio-cli", "gtsam", "numpy"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def result_as_groundtruth(res: OptimizeResult) -> GroundTruth:
    return GroundTruth(res.t_ns, res.p, rotation_to_quat_wxyz(res.R), res.v, res.bias_gyro, res.bias_acc)


def format_covariance_csv(t_ns: np.ndarray, cov: np.ndarray) -> str:
    lines = [COVARIANCE_HEADER]
    for t, c in zip(t_ns, cov.reshape(len(cov), 36)):
        lines.append(f"{int(t)}," + ",".join(f"{x:.9g}" for x in c))
    return "\n".join(lines) + "\n"


def format_timing_csv(res: OptimizeResult) -> str:
    lines = [TIMING_HEADER]
    for k, nf, ms in zip(res.timing_keyframe, res.timing_num_factors, res.timing_update_ms):
        lines.append(f"{int(k)},{int(res.t_ns[k])},{int(nf)},{ms:.4f}")
    return "\n".join(lines) + "\n"


def write_outputs(outdir: str | Path, res: OptimizeResult, run_info: dict,
                  smoothed_covariance: bool = True) -> list[Path]:
    """Write every output file (together: all or none); returns their paths. run_info goes into run.yaml."""
    outdir = Path(outdir)
    ensure_output_dir(outdir)
    texts = {
        "trajectory.tum": format_tum(res.t_ns * 1e-9, res.p, res.R),
        "states.csv": format_groundtruth_csv(result_as_groundtruth(res)),
        "covariance.csv": format_covariance_csv(res.t_ns, res.pose_cov_newest),
        "trajectory_newest.tum": format_tum(res.t_ns * 1e-9, res.p_newest, res.R_newest),
        "timing.csv": format_timing_csv(res),
        "run.yaml": yaml.safe_dump(run_info, sort_keys=False),
    }
    if smoothed_covariance:
        texts[SMOOTHED_COVARIANCE_FILE] = format_covariance_csv(res.t_ns, res.pose_cov)
    elif (outdir / SMOOTHED_COVARIANCE_FILE).exists():  # not one left from an earlier run
        (outdir / SMOOTHED_COVARIANCE_FILE).unlink()
    atomic_write_texts({outdir / name: text for name, text in texts.items()})
    return [outdir / name for name in texts]
