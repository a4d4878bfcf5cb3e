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
from vio_cli.io.csvtable import Bound, Column, CsvSchema, first_line, read_csv
from vio_cli.io.errors import InputError

TRACKS_HEADER = "timestamp_ns,feature_id,u,v"
UV_FORMAT = ".6f"  # u and v in the file: 1e-6 px
TRACKS_HEADER_CAMERAS = "timestamp_ns,camera_id,feature_id,u,v"

_UV = Bound(("u", "v"), PIXELS, "{column_name} = {value:g} is beyond {range} (undistorted pixels of a real camera)")
_SORTED = "rows not sorted by timestamp, then feature_id (or a duplicate observation)"
TRACKS_CSV = CsvSchema(
    columns=(Column("timestamp_ns", "int"), Column("feature_id", "id"), Column("u"), Column("v")),
    header="timestamp_ns", bounds=(_UV,), sorted_by=("timestamp_ns", "feature_id"), sorted_problem=_SORTED)
TRACKS_CAMERAS_CSV = CsvSchema(
    columns=(Column("timestamp_ns", "int"), Column("camera_id", "id"), Column("feature_id", "id"), Column("u"),
             Column("v")),
    header="timestamp_ns", bounds=(_UV,), sorted_by=("timestamp_ns", "camera_id", "feature_id"),
    sorted_problem=_SORTED)
# `vio preintegrate --keyframes`: one integer nanosecond timestamp per line, increasing
KEYFRAME_TIMES = CsvSchema(columns=(Column("timestamp_ns", "int"),), delimiter=None, increasing="timestamp_ns")


def read_tracks(path: str | Path) -> Tracks:
    cameras = first_line(path).startswith(TRACKS_HEADER_CAMERAS)
    table = read_csv(path, TRACKS_CAMERAS_CSV if cameras else TRACKS_CSV)
    camera = table["camera_id"] if cameras else np.zeros(len(table), dtype=np.int64)
    return Tracks(t_ns=table["timestamp_ns"], feature_id=table["feature_id"], uv=table.matrix("u", "v"),
                  camera_id=camera)


def _row_order(tracks: Tracks) -> np.ndarray:
    return np.lexsort((tracks.feature_id, tracks.camera_id, tracks.t_ns))


def format_tracks(tracks: Tracks) -> str:
    order = _row_order(tracks)
    if np.any(tracks.camera_id != 0):
        lines = [TRACKS_HEADER_CAMERAS]
        for t, c, f, (u, v) in zip(tracks.t_ns[order], tracks.camera_id[order], tracks.feature_id[order],
                                   tracks.uv[order]):
            lines.append(f"{int(t)},{int(c)},{int(f)},{u:{UV_FORMAT}},{v:{UV_FORMAT}}")
    else:
        lines = [TRACKS_HEADER]
        for t, f, (u, v) in zip(tracks.t_ns[order], tracks.feature_id[order], tracks.uv[order]):
            lines.append(f"{int(t)},{int(f)},{u:{UV_FORMAT}},{v:{UV_FORMAT}}")
    return "\n".join(lines) + "\n"


def as_written(tracks: Tracks) -> Tracks:
    """The rows as read_tracks reads them back from format_tracks' text: in the file's order, u and v to
    its UV_FORMAT (for a consumer of the rows that must see what a reader of the file sees)."""
    order = _row_order(tracks)
    uv = np.array([float(f"{x:{UV_FORMAT}}") for x in tracks.uv[order].ravel().tolist()]).reshape(-1, 2)
    return Tracks(t_ns=tracks.t_ns[order], feature_id=tracks.feature_id[order], uv=uv,
                  camera_id=tracks.camera_id[order])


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
    if first_line(path).startswith("timestamp_ns"):
        times = read_tracks(path).keyframe_times_ns
    else:
        times = read_csv(path, KEYFRAME_TIMES)["timestamp_ns"]
    if len(times) < 2:
        raise InputError(path, f"need at least 2 keyframe times, found {len(times)}")
    return np.asarray(times, dtype=np.int64)
