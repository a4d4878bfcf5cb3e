"""The files `vio optimize` writes to OUTDIR (each through an atomic rename).

trajectory.tum   keyframe body (IMU) poses T_WB, TUM format: t[s] tx ty tz qx qy qz qw
states.csv       EuRoC ground-truth columns: timestamp_ns, p, q (w first), v, bg, ba
covariance.csv   `# timestamp_ns, c00..c55`, then per keyframe the 36 row-major entries of the 6x6
                 marginal covariance of the pose, tangent [rotation, translation] in the body frame
                 (GTSAM Pose3 right perturbation, as the NEES of eq. 56-57 needs), the final
                 smoothed marginal (iSAM2: after the last update; batch: of the final solution)
timing.csv       `keyframe,timestamp_ns,num_factors,update_ms` per solver update
run.yaml         config, versions, sha256 of the inputs, counts
"""

from __future__ import annotations

import hashlib
import importlib.metadata
from pathlib import Path

import numpy as np
import yaml

from vio_cli.backend.smoother import OptimizeResult
from vio_cli.geometry.quaternion import rotation_to_quat_wxyz
from vio_cli.io.atomic import ensure_output_dir, atomic_write_text
from vio_cli.io.euroc import GroundTruth, format_groundtruth_csv
from vio_cli.io.tum import format_tum

OUTPUT_FILES = ("trajectory.tum", "states.csv", "covariance.csv", "timing.csv", "run.yaml")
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


def write_outputs(outdir: str | Path, res: OptimizeResult, run_info: dict) -> list[Path]:
    """Write every output file; returns their paths. run_info goes into run.yaml."""
    outdir = Path(outdir)
    ensure_output_dir(outdir)
    texts = {
        "trajectory.tum": format_tum(res.t_ns * 1e-9, res.p, res.R),
        "states.csv": format_groundtruth_csv(result_as_groundtruth(res)),
        "covariance.csv": format_covariance_csv(res.t_ns, res.pose_cov),
        "timing.csv": format_timing_csv(res),
        "run.yaml": yaml.safe_dump(run_info, sort_keys=False),
    }
    paths = []
    for name in OUTPUT_FILES:
        atomic_write_text(outdir / name, texts[name])
        paths.append(outdir / name)
    return paths
