"""tracks.csv: feature observations at keyframes, the contract between front end and back end.

    header: timestamp_ns,feature_id,u,v
    one row per observation; u, v are undistorted pixel coordinates of cam0 under the
    pinhole intrinsics of cam0/sensor.yaml; feature_id is stable along a track; rows are
    sorted by timestamp, then feature_id; the keyframes are the distinct timestamps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.io.atomic import atomic_write_text
from vio_cli.io.csvtable import read_numeric_table
from vio_cli.io.errors import InputError

TRACKS_HEADER = "timestamp_ns,feature_id,u,v"


@dataclass(frozen=True)
class Tracks:
    t_ns: np.ndarray  # (M,) int64
    feature_id: np.ndarray  # (M,) int64
    uv: np.ndarray  # (M,2) undistorted pixels

    def __len__(self) -> int:
        return len(self.t_ns)

    @property
    def keyframe_times_ns(self) -> np.ndarray:
        return np.unique(self.t_ns)


def read_tracks(path: str | Path) -> Tracks:
    path = Path(path)
    t, rest, lines = read_numeric_table(path, 4, increasing_first=False, header_prefix="timestamp_ns")
    fid = rest[:, 0]
    if np.any(fid != np.round(fid)) or np.any(fid < 0):
        k = int(np.argmax((fid != np.round(fid)) | (fid < 0)))
        raise InputError(path, f"feature_id must be a non-negative integer, got {fid[k]!r}", line=int(lines[k]))
    fid = fid.astype(np.int64)
    if len(t) > 1:
        dt = np.diff(t)
        out_of_order = (dt < 0) | ((dt == 0) & (np.diff(fid) <= 0))
        if out_of_order.any():
            k = int(np.argmax(out_of_order)) + 1
            raise InputError(path, "rows not sorted by timestamp, then feature_id (or a duplicate observation)",
                             line=int(lines[k]))
    return Tracks(t_ns=t, feature_id=fid, uv=rest[:, 1:3].copy())


def format_tracks(tracks: Tracks) -> str:
    order = np.lexsort((tracks.feature_id, tracks.t_ns))
    lines = [TRACKS_HEADER]
    for t, f, (u, v) in zip(tracks.t_ns[order], tracks.feature_id[order], tracks.uv[order]):
        lines.append(f"{int(t)},{int(f)},{u:.6f},{v:.6f}")
    return "\n".join(lines) + "\n"


def write_tracks(path: str | Path, tracks: Tracks) -> None:
    atomic_write_text(path, format_tracks(tracks))
