"""Feature observations at keyframes: the front end's output and the back end's input."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def track_starts(feature_id: np.ndarray, keyframe: np.ndarray, max_gap_keyframes: int) -> tuple[np.ndarray, np.ndarray]:
    """Observations (feature id and keyframe index per row) in (feature, keyframe) order, and whether each
    starts a track: its feature's first, or one seen again more than `max_gap_keyframes` keyframes after
    its last (0: never; the back end's vision.max_track_gap). Returns (the order, the starts in it)."""
    order = np.lexsort((keyframe, feature_id))
    fid, kk = feature_id[order], keyframe[order]
    starts = np.ones(len(order), dtype=bool)
    starts[1:] = (fid[1:] != fid[:-1]) | ((kk[1:] - kk[:-1] > max_gap_keyframes) & (max_gap_keyframes > 0))
    return order, starts


@dataclass(frozen=True)
class Tracks:
    """One row per observation: undistorted pixel coordinates `uv` of feature `feature_id` in camera
    `camera_id` (0 = cam0, the index into the dataset's cameras) at keyframe time `t_ns`."""

    t_ns: np.ndarray  # (M,) int64
    feature_id: np.ndarray  # (M,) int64
    uv: np.ndarray  # (M,2) undistorted pixels
    camera_id: np.ndarray | None = None  # (M,) int64; None: every row in cam0

    def __post_init__(self):
        if self.camera_id is None:
            object.__setattr__(self, "camera_id", np.zeros(len(self.t_ns), dtype=np.int64))

    def __len__(self) -> int:
        return len(self.t_ns)

    @property
    def keyframe_times_ns(self) -> np.ndarray:
        return np.unique(self.t_ns)

    def select(self, rows: np.ndarray) -> "Tracks":
        """The rows `rows` (a boolean mask or indices)."""
        return Tracks(self.t_ns[rows], self.feature_id[rows], self.uv[rows], self.camera_id[rows])

    def split_at_gaps(self, max_gap_keyframes: int) -> "Tracks":
        """The same rows, a feature's observations renumbered as a new track wherever it was not seen for
        more than `max_gap_keyframes` keyframes (of this table's keyframes), as a front end that lost a
        feature re-detects it under a new id; the same test as the back end's vision.max_track_gap. New
        ids are 0.. in order of (original id, time); rows stay in their order."""
        if len(self) == 0:
            return self
        order, starts = track_starts(self.feature_id, np.searchsorted(self.keyframe_times_ns, self.t_ns),
                                     max_gap_keyframes)
        ids = np.empty(len(order), dtype=np.int64)
        ids[order] = np.cumsum(starts) - 1
        return Tracks(self.t_ns, ids, self.uv, self.camera_id)

    def track_lengths(self) -> np.ndarray:
        """Number of keyframe observations of each track (feature id)."""
        _, counts = np.unique(self.feature_id, return_counts=True)
        return counts


@dataclass(frozen=True)
class FrontendStats:
    """Per processed frame: what the front end did and how long it took (frontend_stats.csv)."""

    t_ns: np.ndarray
    tracked: np.ndarray  # tracks continued from the previous frame
    new: np.ndarray  # features detected
    rejected: np.ndarray  # tracks dropped by the forward-backward check, RANSAC or as fixed in the image
    is_keyframe: np.ndarray
    time_ms: np.ndarray  # processing time, image decoding excluded
    detect_ms: np.ndarray
    track_ms: np.ndarray
    reject_ms: np.ndarray
    keyframe_ms: np.ndarray
    decode_ms: np.ndarray
    repeated: np.ndarray | None = None  # bool: the previous frame sent twice, skipped (None: not recorded)

    def __len__(self) -> int:
        return len(self.t_ns)
