"""frontend.keyframe_rows: tracks.csv keyframe by keyframe while the front end runs, each keyframe released
once its rows are final, the same rows as the file (tracker.keep_long_tracks) in the end."""

from __future__ import annotations

import numpy as np

from vio_cli.data import Tracks
from vio_cli.frontend.keyframe_rows import KeyframeRows
from vio_cli.frontend.tracker import MIN_TRACK_KEYFRAMES, keep_long_tracks


def _keyframe(t, ids):
    ids = np.asarray(ids, np.int64)
    return t, ids, np.column_stack([ids * 1.0, ids * 2.0 + t])


def test_a_keyframe_waits_for_its_new_tracks_and_keeps_the_rows_tracks_csv_keeps():
    rows = KeyframeRows(MIN_TRACK_KEYFRAMES)
    # keyframe 10: tracks 1, 2 (new); both alive after it: undecided
    assert rows.keyframe(*_keyframe(10, [1, 2]), pending=np.array([1, 2])) == []
    # keyframe 20: 1 again (confirmed), 2 gone, 3 new and alive, 4 new and lost (kept for a re-try)
    released = rows.keyframe(*_keyframe(20, [1, 3, 4]), pending=np.array([1, 3, 4]))
    assert [(t, ids.tolist()) for t, ids, _ in released] == [(10, [1])]  # 2: seen once, never again
    # keyframe 30: 4 re-found, 3 gone: keyframe 20 is final, and so is 30 (both its tracks were seen before)
    released = rows.keyframe(*_keyframe(30, [1, 4]), pending=np.array([1]))
    assert [(t, ids.tolist()) for t, ids, _ in released] == [(20, [1, 4]), (30, [1, 4])]
    np.testing.assert_array_equal(released[1][2], [[1.0, 32.0], [4.0, 38.0]])
    # keyframe 40 sees only a new track: undecided while it lives; the sequence ends, and keyframe 40 has no
    # row of tracks.csv (one view): dropped
    assert rows.keyframe(*_keyframe(40, [5]), pending=np.array([5])) == []
    assert rows.finish() == []


def test_released_rows_are_keep_long_tracks_of_all_rows_on_random_streams():
    rng = np.random.default_rng(3)
    for _ in range(20):
        rows, alive, next_id = KeyframeRows(MIN_TRACK_KEYFRAMES), [], 0
        all_t, all_ids, released = [], [], []
        for t in range(0, 400, 10):
            alive = [f for f in alive if rng.random() < 0.7]
            born = list(range(next_id, next_id + int(rng.integers(0, 6))))
            next_id += len(born)
            alive += born
            seen = [f for f in alive if rng.random() < 0.8]  # the others are lost for now, still pending
            if not seen:
                continue
            _, ids, uv = _keyframe(t, seen)
            all_t.append(np.full(len(ids), t))
            all_ids.append(ids)
            released += rows.keyframe(t, ids, uv, pending=np.array(alive, np.int64))
        released += rows.finish()
        everything = Tracks(np.concatenate(all_t), np.concatenate(all_ids), np.zeros((sum(map(len, all_ids)), 2)))
        expected = keep_long_tracks(everything, MIN_TRACK_KEYFRAMES)
        np.testing.assert_array_equal(np.concatenate([np.full(len(i), t) for t, i, _ in released]), expected.t_ns)
        np.testing.assert_array_equal(np.concatenate([i for _, i, _ in released]), expected.feature_id)
