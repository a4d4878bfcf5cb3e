"""The front end's tracks against the exact ground truth of a rendered simulation (tests, benchmarks).

A track is anchored where it was detected: that pixel, back-projected through the true camera
pose onto the room's surfaces (vio_cli.simulation.render.backproject_to_walls), is the 3-D point
whose texture the tracker follows; its true position in any later frame is that point projected
through the true pose of that frame (project_points), in undistorted pixels like tracks.csv.
"""

from __future__ import annotations

import numpy as np

from vio_cli.data import Tracks
from vio_cli.simulation.render import backproject_to_walls, project_points


def _frame_index(sim, t_ns: np.ndarray) -> np.ndarray:
    """Frames of the simulation at timestamps t_ns of the camera clock (cam0/data.csv, tracks.csv)."""
    stamps = sim.frame_stamp_ns
    k = np.searchsorted(stamps, t_ns)
    if np.any(k >= len(stamps)) or np.any(stamps[np.minimum(k, len(stamps) - 1)] != t_ns):
        raise ValueError("observation times that are not frames of the simulation")
    return k


def ground_truth_errors(sim, tracks: Tracks, all_frames: Tracks) -> np.ndarray:
    """Pixel error (undistorted) of every row of `tracks` not on its track's detection frame.

    `all_frames` holds every frame's observations (TrackingResult.all_frames); a track's first
    row there is its detection.
    """
    ids, first = np.unique(all_frames.feature_id, return_index=True)
    birth_t = all_frames.t_ns[first]
    points = np.empty((len(ids), 3))
    for t in np.unique(birth_t):
        k = birth_t == t
        T_WC = sim.camera_pose(int(_frame_index(sim, np.array([t]))[0]))
        points[k] = backproject_to_walls(sim, T_WC, all_frames.uv[first[k]], distorted=False)
    slot = np.searchsorted(ids, tracks.feature_id)
    later = tracks.t_ns != birth_t[slot]
    errors = []
    for t in np.unique(tracks.t_ns[later]):
        rows = later & (tracks.t_ns == t)
        T_WC = sim.camera_pose(int(_frame_index(sim, np.array([t]))[0]))
        uv, _ = project_points(sim, T_WC, points[slot[rows]], distorted=False)
        errors.append(np.linalg.norm(uv - tracks.uv[rows], axis=1))
    return np.concatenate(errors) if errors else np.empty(0)


def track_survival(all_frames: Tracks) -> np.ndarray:
    """Number of frames each track lived (observations per feature id)."""
    _, counts = np.unique(all_frames.feature_id, return_counts=True)
    return counts
