"""Readers for `vio evaluate`: estimates (TUM files, EuRoC-format CSVs, `vio optimize` output folders,
whose files vio_cli.io.optimize_outputs defines) and ground truth (EuRoC ASL folders, EuRoC
ground-truth CSVs, TUM files), as evo trajectories with the extras that come with them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vio_cli.data import Trajectory
from vio_cli.evaluation.data import Estimate, GroundTruthTrajectory, pose_trajectory
from vio_cli.io.dataset import open_dataset
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import read_groundtruth_csv
from vio_cli.io.optimize_outputs import read_optimize_outputs
from vio_cli.io.tum import read_tum

# Seconds since 1970 are ~1.7e9 and sequence-relative seconds are smaller; nanoseconds since
# 1970 are ~1.7e18. Anything above 1e14 cannot be seconds (3 million years).
NANOSECOND_THRESHOLD = 1e14


def _tum_seconds(t: np.ndarray, path: Path) -> tuple[np.ndarray, tuple[str, ...]]:
    """TUM timestamps are seconds by the format, but some tools write nanoseconds: detect and say."""
    if len(t) and np.median(np.abs(t)) > NANOSECOND_THRESHOLD:
        return t * 1e-9, (f"{path}: timestamps look like nanoseconds (e.g. {t[0]:.0f}); converted to seconds",)
    return t, ()


def _evo_trajectory(tum: Trajectory, path: Path, name: str):
    t_s, notes = _tum_seconds(tum.t_s, path)
    return pose_trajectory(t_s, tum.p, tum.R, name=name), notes


def read_tum_trajectory(path: str | Path, name: str = ""):
    """A TUM file as an evo trajectory, and notes on what was detected (nanosecond stamps)."""
    path = Path(path)
    return _evo_trajectory(read_tum(path), path, name)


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


def _states_trajectory(states, name: str):
    return pose_trajectory(states.t_ns * 1e-9, states.p, states.R, name=name)


def load_estimate(path: str | Path, label: str | None = None) -> Estimate:
    """An estimate from a TUM file, a EuRoC-format CSV, or a `vio optimize` output folder."""
    path = Path(path)
    states = covariances = poses = timing = initial_state = None
    if path.is_dir():
        name = label or path.name
        outputs = read_optimize_outputs(path)
        traj, notes = _evo_trajectory(outputs.trajectory, path, name)
        states, covariances, timing = outputs.states, outputs.covariance, outputs.timing
        initial_state = outputs.initial_state
        if outputs.covariance_poses is not None:
            poses, _ = _evo_trajectory(outputs.covariance_poses, path, name)
    elif not path.exists():
        raise InputError(path, "estimate not found")
    else:
        name = label or path.stem
        if _is_euroc_csv(path):
            states = read_groundtruth_csv(path)
            traj, notes = _states_trajectory(states, name), ()
        else:
            traj, notes = read_tum_trajectory(path, name)
    if traj.num_poses < 2:
        raise InputError(path, f"needs at least 2 poses, found {traj.num_poses}")
    return Estimate(trajectory=traj, label=name, source=str(path), states=states, covariances=covariances,
                    covariance_poses=poses, timing=timing, notes=notes, initial_state=initial_state)


def load_groundtruth(path) -> GroundTruthTrajectory:
    """Ground truth from a EuRoC ASL folder, a ROS bag, a EuRoC ground-truth CSV, or a TUM file (or an
    already opened Dataset)."""
    states = None
    notes: tuple[str, ...] = ()
    dataset = None
    if not isinstance(path, (str, Path)):
        dataset = path
    else:
        path = Path(path)
        if not path.exists():
            raise InputError(path, "ground truth not found")
        if path.is_dir() or path.suffix in (".bag", ".mcap"):  # a dataset: an ASL folder or a ROS bag
            dataset = open_dataset(path)
    if dataset is not None:
        source = dataset.file("groundtruth")
        if not dataset.has_groundtruth():
            raise InputError(source, "file not found (the dataset has no ground truth)")
        states = dataset.groundtruth()
        traj = _states_trajectory(states, "ground truth")
    elif _is_euroc_csv(path):
        states = read_groundtruth_csv(path)
        traj, source = _states_trajectory(states, "ground truth"), path
    else:
        traj, notes = read_tum_trajectory(path, "ground truth")
        source = path
    if traj.num_poses < 2:
        raise InputError(source, f"needs at least 2 poses, found {traj.num_poses}")
    return GroundTruthTrajectory(trajectory=traj, source=str(source), states=states, notes=notes)
