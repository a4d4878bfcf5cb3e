"""tracks.csv keyframe by keyframe, while the front end runs: for a back end that takes each keyframe as
soon as its rows are final (`vio run` streaming, vio_cli.pipeline.stream).

tracks.csv keeps the observations of the tracks seen at MIN_TRACK_KEYFRAMES keyframes or more (one view
constrains nothing: tracker.keep_long_tracks). A keyframe's row of a track seen there for the first time is
therefore known only once the track reaches another keyframe, or once it can no longer (neither alive nor
kept for a re-try): the keyframe's rows are final when none of its tracks is still undecided. Keyframes
are released in order, those left without a row dropped (as tracks.csv, whose keyframes are its
timestamps, has none of them). What the fixed-region filter removes at the end of the sequence
(FixedRegionFilter.select_output: tracks later found fixed in the image) is not known here: the consumer
compares with the tracks.csv written.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class KeyframeRows:
    """Collects each keyframe's observations and releases the keyframes whose rows are final."""

    def __init__(self, min_keyframes: int):
        self.min_keyframes = min_keyframes
        self.seen: dict[int, int] = {}  # feature id -> keyframes it was observed at so far
        self.waiting: deque = deque()  # (t_ns, feature ids, uv) not yet released, in time order

    def keyframe(self, t_ns: int, feature_id: np.ndarray, uv: np.ndarray, pending: np.ndarray
                 ) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Add keyframe t_ns's observations; `pending`: the ids of the tracks that may be observed at a later
        keyframe (alive, or lost and re-tried). Returns the keyframes released: (t_ns, ids, uv) of the rows
        tracks.csv keeps, in time order."""
        seen = self.seen
        for fid in feature_id.tolist():
            seen[fid] = seen.get(fid, 0) + 1
        self.waiting.append((int(t_ns), feature_id, uv))
        return self._release(pending)

    def finish(self) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """The sequence ended: every keyframe left is final."""
        return self._release(np.empty(0, np.int64))

    def _release(self, pending: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        released = []
        while self.waiting:
            t_ns, ids, uv = self.waiting[0]
            counts = np.fromiter((self.seen[f] for f in ids.tolist()), np.int64, len(ids))
            short = counts < self.min_keyframes
            if np.any(short & np.isin(ids, pending)):
                break  # a track seen here once so far may yet reach another keyframe
            self.waiting.popleft()
            if not short.all():
                released.append((t_ns, ids[~short], uv[~short]))
        return released
