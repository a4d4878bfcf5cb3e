"""frontend_stats.csv, written by `vio track` beside tracks.csv: one row per processed frame,

    timestamp_ns,tracked,new,rejected,is_keyframe,time_ms,repeated

(tracks continued, features detected, tracks rejected, whether the frame became a keyframe, the
processing time in ms, image decoding excluded, and whether the frame repeated the previous one and
was skipped). Files without the last column (written before it existed) are read too."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vio_cli.data import FrontendStats
from vio_cli.io.atomic import atomic_write_text
from vio_cli.io.csvtable import read_numeric_table
from vio_cli.io.textfile import read_input_text

STATS_FILE = "frontend_stats.csv"
STATS_HEADER = "timestamp_ns,tracked,new,rejected,is_keyframe,time_ms,repeated"


def stats_path_beside(tracks_path: str | Path) -> Path:
    return Path(tracks_path).with_name(STATS_FILE)


def format_frontend_stats(stats: FrontendStats) -> str:
    lines = [STATS_HEADER]
    repeated = stats.repeated if stats.repeated is not None else np.zeros(len(stats), bool)
    for row in zip(stats.t_ns, stats.tracked, stats.new, stats.rejected, stats.is_keyframe, stats.time_ms, repeated):
        lines.append(f"{int(row[0])},{int(row[1])},{int(row[2])},{int(row[3])},{int(row[4])},{row[5]:.3f},{int(row[6])}")
    return "\n".join(lines) + "\n"


def write_frontend_stats(path: str | Path, stats: FrontendStats) -> None:
    atomic_write_text(path, format_frontend_stats(stats))


def read_frontend_stats(path: str | Path) -> FrontendStats:
    """The columns of the file (the timing breakdown that is not written is NaN)."""
    ncols = 7 if read_input_text(path).split("\n", 1)[0].strip() == STATS_HEADER else 6
    t, rest, _ = read_numeric_table(path, ncols, header_prefix="timestamp_ns")
    nan = np.full(len(t), np.nan)
    return FrontendStats(t_ns=t, tracked=rest[:, 0].astype(np.int64), new=rest[:, 1].astype(np.int64),
                         rejected=rest[:, 2].astype(np.int64), is_keyframe=rest[:, 3] != 0, time_ms=rest[:, 4].copy(),
                         detect_ms=nan, track_ms=nan, reject_ms=nan, keyframe_ms=nan, decode_ms=nan,
                         repeated=rest[:, 5] != 0 if ncols == 7 else None)
