"""tracks.csv: feature observations at keyframes, the contract between front end and back end.

    header: timestamp_ns,feature_id,u,v            (every row in cam0)
        or: timestamp_ns,camera_id,feature_id,u,v  (several cameras; camera_id indexes the dataset's)
    one row per observation; u, v are undistorted pixel coordinates under the pinhole intrinsics of
    the camera's sensor.yaml; feature_id is stable along a track; rows are sorted by timestamp, then
    camera, then feature_id; the keyframes are the distinct timestamps.

Also the keyframe-times files `vio preintegrate --keyframes` takes: a tracks.csv, or one integer
nanosecond timestamp per line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vio_cli.data import Tracks
from vio_cli.data.ranges import PIXELS
from vio_cli.io.atomic import atomic_write_text
from vio_cli.io.csvtable import read_numeric_table
from vio_cli.io.errors import InputError

TRACKS_HEADER = "timestamp_ns,feature_id,u,v"
TRACKS_HEADER_CAMERAS = "timestamp_ns,camera_id,feature_id,u,v"


# ids are read as float64 columns: integers above 2^53 lose digits (two features would share an id)
MAX_ID = 2 ** 53


def _non_negative_integers(x: np.ndarray, name: str, path: Path, lines: np.ndarray) -> np.ndarray:
    big = x >= MAX_ID
    if big.any():
        k = int(np.argmax(big))
        raise InputError(path, f"{name} {x[k]:g} is beyond {MAX_ID} (2^53, the largest id read exactly)",
                         line=int(lines[k]))
    bad = (x != np.round(x)) | (x < 0)
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(path, f"{name} must be a non-negative integer, got {x[k]!r}", line=int(lines[k]))
    return x.astype(np.int64)


def read_tracks(path: str | Path) -> Tracks:
    path = Path(path)
    first = ""
    if path.is_file():
        with open(path, errors="replace") as fh:
            first = fh.readline().strip()
    if first.startswith(TRACKS_HEADER_CAMERAS):
        t, rest, lines = read_numeric_table(path, 5, increasing_first=False, header_prefix="timestamp_ns")
        camera = _non_negative_integers(rest[:, 0], "camera_id", path, lines)
        rest = rest[:, 1:]
    else:
        t, rest, lines = read_numeric_table(path, 4, increasing_first=False, header_prefix="timestamp_ns")
        camera = np.zeros(len(t), dtype=np.int64)
    fid = _non_negative_integers(rest[:, 0], "feature_id", path, lines)
    far = np.abs(rest[:, 1:3]) > PIXELS.hi
    if far.any():
        k, c = np.argwhere(far)[0]
        raise InputError(path, f"{'uv'[c]} = {rest[k, 1 + c]:g} is beyond {PIXELS} (undistorted pixels of a real "
                               f"camera)", line=int(lines[k]))
    if len(t) > 1:
        dt, dc, df = np.diff(t), np.diff(camera), np.diff(fid)
        out_of_order = (dt < 0) | ((dt == 0) & ((dc < 0) | ((dc == 0) & (df <= 0))))
        if out_of_order.any():
            k = int(np.argmax(out_of_order)) + 1
            raise InputError(path, "rows not sorted by timestamp, then feature_id (or a duplicate observation)",
                             line=int(lines[k]))
    return Tracks(t_ns=t, feature_id=fid, uv=rest[:, 1:3].copy(), camera_id=camera)


def format_tracks(tracks: Tracks) -> str:
    order = np.lexsort((tracks.feature_id, tracks.camera_id, tracks.t_ns))
    if np.any(tracks.camera_id != 0):
        lines = [TRACKS_HEADER_CAMERAS]
        for t, c, f, (u, v) in zip(tracks.t_ns[order], tracks.camera_id[order], tracks.feature_id[order],
                                   tracks.uv[order]):
            lines.append(f"{int(t)},{int(c)},{int(f)},{u:.6f},{v:.6f}")
    else:
        lines = [TRACKS_HEADER]
        for t, f, (u, v) in zip(tracks.t_ns[order], tracks.feature_id[order], tracks.uv[order]):
            lines.append(f"{int(t)},{int(f)},{u:.6f},{v:.6f}")
    return "\n".join(lines) + "\n"


def write_tracks(path: str | Path, tracks: Tracks) -> None:
    atomic_write_text(path, format_tracks(tracks))


def read_keyframe_times(path: str | Path) -> np.ndarray:
    """Keyframe times (int64 ns, increasing) from a tracks.csv or a plain file of timestamps.

    A tracks.csv (header ``timestamp_ns,...``) gives its distinct timestamps; any other file must
    hold one integer nanosecond timestamp per line (blank lines and lines starting with # are
    skipped), strictly increasing. At least two times are required.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    with open(path, "r", errors="replace") as fh:
        first_line = fh.readline().strip()
    if first_line.startswith("timestamp_ns"):
        times = read_tracks(path).keyframe_times_ns
    else:
        times, _, _ = read_numeric_table(path, 1, delimiter=None, increasing_first=True)
    if len(times) < 2:
        raise InputError(path, f"need at least 2 keyframe times, found {len(times)}")
    return np.asarray(times, dtype=np.int64)
