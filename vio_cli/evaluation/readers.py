"""Readers for `vio evaluate`: estimates (TUM files, `vio optimize` output folders) and ground
truth (EuRoC ASL folders, EuRoC ground-truth CSV, TUM files).

Formats of a `vio optimize` output folder (this module defines them; the optimizer writes them):
- trajectory.tum: ``timestamp tx ty tz qx qy qz qw`` (seconds);
- states.csv: the EuRoC ground-truth columns ``timestamp_ns, p(3), q w-first(4), v(3), bg(3), ba(3)``
  after a header line starting with '#';
- covariance.csv: per keyframe ``timestamp_ns`` and the 36 entries, row-major, of the 6x6 marginal
  pose covariance in the body frame, rotation first (optional '#' header);
- trajectory_newest.tum (optional): the poses covariance.csv belongs to, when they differ from
  trajectory.tum (`vio optimize`: each keyframe's estimate when it was the newest, whose covariance
  covariance.csv holds); without it the covariances belong to trajectory.tum;
- timing.csv: header ``keyframe,timestamp_ns,num_factors,update_ms``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vio_cli.evaluation.data import Estimate, GroundTruthTrajectory, PoseCovariances, States, Timing, pose_trajectory
from vio_cli.io.csvtable import read_numeric_table
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import groundtruth_path, read_groundtruth_csv
from vio_cli.io.tum import read_tum

# Seconds since 1970 are ~1.7e9 and sequence-relative seconds are smaller; nanoseconds since
# 1970 are ~1.7e18. Anything above 1e14 cannot be seconds (3 million years).
NANOSECOND_THRESHOLD = 1e14

TRAJECTORY_FILE = "trajectory.tum"
STATES_FILE = "states.csv"
COVARIANCE_FILE = "covariance.csv"
COVARIANCE_POSES_FILE = "trajectory_newest.tum"
TIMING_FILE = "timing.csv"
TIMING_HEADER = "keyframe,timestamp_ns,num_factors,update_ms"


def _tum_seconds(t: np.ndarray, path: Path) -> tuple[np.ndarray, tuple[str, ...]]:
    """TUM timestamps are seconds by the format, but some tools write nanoseconds: detect and say."""
    if len(t) and np.median(np.abs(t)) > NANOSECOND_THRESHOLD:
        return t * 1e-9, (f"{path}: timestamps look like nanoseconds (e.g. {t[0]:.0f}); converted to seconds",)
    return t, ()


def read_tum_trajectory(path: str | Path, name: str = ""):
    path = Path(path)
    tum = read_tum(path)
    t_s, notes = _tum_seconds(tum.t_s, path)
    return pose_trajectory(t_s, tum.p, tum.R, name=name), notes


def _read_euroc_states(path: Path, name: str = ""):
    gt = read_groundtruth_csv(path)
    t_s = gt.t_ns * 1e-9
    traj = pose_trajectory(t_s, gt.p, gt.R, name=name)
    return traj, States(t_s=t_s, v=gt.v, bg=gt.bg, ba=gt.ba)


def read_covariance_csv(path: str | Path) -> PoseCovariances:
    path = Path(path)
    t, rest, lines = read_numeric_table(path, 37)
    cov = rest.reshape(-1, 6, 6)
    asym = np.abs(cov - np.swapaxes(cov, 1, 2)).max(axis=(1, 2))
    scale = np.abs(cov).max(axis=(1, 2))
    bad = asym > 1e-6 * np.maximum(scale, 1e-300)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(path, f"covariance is not symmetric (asymmetry {asym[k]:.3g})", line=int(lines[k]))
    eig_min = np.linalg.eigvalsh(0.5 * (cov + np.swapaxes(cov, 1, 2)))[:, 0]
    bad = eig_min <= 0
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(path, f"covariance is not positive definite (smallest eigenvalue {eig_min[k]:.3g})",
                         line=int(lines[k]))
    return PoseCovariances(t_s=t * 1e-9, cov=cov)


def read_timing_csv(path: str | Path) -> Timing:
    path = Path(path)
    keyframe, rest, lines = read_numeric_table(path, 4, header_prefix=TIMING_HEADER.split(",")[0], increasing_first=False)
    if (rest[:, 2] < 0).any():
        k = int(np.argmax(rest[:, 2] < 0))
        raise InputError(path, "update_ms is negative", line=int(lines[k]))
    return Timing(keyframe=keyframe, t_s=rest[:, 0] * 1e-9, num_factors=rest[:, 1].astype(np.int64),
                  update_ms=rest[:, 2].copy())


def _is_euroc_csv(path: Path) -> bool:
    """EuRoC CSV rows are comma-separated; TUM rows are space-separated."""
    if not path.is_file():
        raise InputError(path, "file not found")
    with open(path, errors="replace") as fh:
        for raw in fh:
            s = raw.strip()
            if s and not s.startswith("#"):
                return "," in s
    raise InputError(path, "no data rows")


def _with_poses(cov: PoseCovariances, path: Path, name: str) -> PoseCovariances:
    """Attach the poses the covariances belong to: one per covariance row, at the same times."""
    poses, _ = read_tum_trajectory(path, name)
    if poses.num_poses != len(cov.t_s) or np.abs(poses.timestamps - cov.t_s).max() > 1e-6:
        raise InputError(path, f"its {poses.num_poses} poses are not at the {len(cov.t_s)} times of "
                               f"{COVARIANCE_FILE} beside it")
    return PoseCovariances(t_s=cov.t_s, cov=cov.cov, poses=poses)


def load_estimate(path: str | Path, label: str | None = None) -> Estimate:
    """An estimate from a TUM file, a EuRoC-format CSV, or a `vio optimize` output folder."""
    path = Path(path)
    states = covariances = timing = None
    if path.is_dir():
        name = label or path.name
        tum = path / TRAJECTORY_FILE
        if not tum.is_file():
            raise InputError(path, f"not a `vio optimize` output folder (no {TRAJECTORY_FILE} inside)")
        traj, notes = read_tum_trajectory(tum, name)
        if (path / STATES_FILE).is_file():
            _, states = _read_euroc_states(path / STATES_FILE, name)
        if (path / COVARIANCE_FILE).is_file():
            covariances = read_covariance_csv(path / COVARIANCE_FILE)
            if (path / COVARIANCE_POSES_FILE).is_file():
                covariances = _with_poses(covariances, path / COVARIANCE_POSES_FILE, name)
        if (path / TIMING_FILE).is_file():
            timing = read_timing_csv(path / TIMING_FILE)
    elif not path.exists():
        raise InputError(path, "estimate not found")
    else:
        name = label or path.stem
        if _is_euroc_csv(path):
            traj, states = _read_euroc_states(path, name)
            notes = ()
        else:
            traj, notes = read_tum_trajectory(path, name)
    if traj.num_poses < 2:
        raise InputError(path, f"needs at least 2 poses, found {traj.num_poses}")
    return Estimate(trajectory=traj, label=name, source=str(path), states=states, covariances=covariances,
                    timing=timing, notes=notes)


def load_groundtruth(path: str | Path) -> GroundTruthTrajectory:
    """Ground truth from a EuRoC ASL folder, a EuRoC ground-truth CSV, or a TUM file."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "ground truth not found")
    states = None
    notes: tuple[str, ...] = ()
    if path.is_dir():
        csv = groundtruth_path(path)
        if not csv.is_file():
            raise InputError(csv, "file not found (the dataset has no ground truth)")
        traj, states = _read_euroc_states(csv, "ground truth")
        source = csv
    elif _is_euroc_csv(path):
        traj, states = _read_euroc_states(path, "ground truth")
        source = path
    else:
        traj, notes = read_tum_trajectory(path, "ground truth")
        source = path
    if traj.num_poses < 2:
        raise InputError(source, f"needs at least 2 poses, found {traj.num_poses}")
    return GroundTruthTrajectory(trajectory=traj, source=str(source), states=states, notes=notes)
