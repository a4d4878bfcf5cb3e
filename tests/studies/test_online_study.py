"""vio_cli.studies.online, as bench_vs_gtsam uses it: the runner applies a config file as `vio optimize
--config` does (the paper circle runs with configs/optimize_local_map.yaml), and tracks renumbered as a
real front end's (--front-end-ids)."""

import shutil
from pathlib import Path

import numpy as np

from vio_cli.data import Tracks
from vio_cli.io.tracks import read_tracks
from vio_cli.studies.online import run_online, with_front_end_ids

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data"


def test_run_online_applies_a_config_file(tmp_path):
    folder = tmp_path / "sample"
    shutil.copytree(SAMPLE, folder)
    config = tmp_path / "optimize.yaml"
    config.write_text("output:\n  smoothed_covariance: false\n")  # the default writes covariance_smoothed.csv
    run = run_online(folder, "out", "groundtruth", (), config)
    assert run.exit_code == 0, run.error
    assert (folder / "out" / "trajectory_newest.tum").is_file()
    assert not (folder / "out" / "covariance_smoothed.csv").exists()
    # the sample's own tracks (2.5 Hz x 50, 14 m) from the ground truth: final 1.0 %, online 1.6 % of the path
    assert 0 < run.final_percent < 1.5 and 0 < run.realtime_percent < 2.5


def test_split_at_gaps_renumbers_a_feature_seen_again_after_a_gap():
    """Feature 7 at keyframes 0,1,2 and again at 9 (a gap of 7 > 5) becomes two tracks; feature 3 at 0
    and 6 (a gap of 6) two; feature 5 at 2 and 7 (a gap of 5, not more) stays one. Rows keep their order."""
    t = np.array([0, 1, 2, 9, 0, 6, 2, 7, 3, 4, 5, 8]) * 200_000_000 + 10**18
    fid = np.array([7, 7, 7, 7, 3, 3, 5, 5, 1, 1, 1, 1])
    uv = np.arange(2 * len(t), dtype=float).reshape(-1, 2)
    split = Tracks(t, fid, uv).split_at_gaps(5)
    np.testing.assert_array_equal(split.t_ns, t)
    np.testing.assert_array_equal(split.uv, uv)
    # ordered by (old id, time): 1 -> 0; 3 at 0 -> 1, at 6 -> 2; 5 -> 3; 7 at 0-2 -> 4, at 9 -> 5
    np.testing.assert_array_equal(split.feature_id, [4, 4, 4, 5, 1, 2, 3, 3, 0, 0, 0, 0])
    # no gap is longer than 10**9 keyframes: only renumbered, 0.. in order of the old ids
    no_split = Tracks(t, fid, uv).split_at_gaps(10**9).feature_id
    np.testing.assert_array_equal(no_split, [3, 3, 3, 3, 1, 1, 2, 2, 0, 0, 0, 0])


def test_with_front_end_ids_writes_the_renumbered_tracks_beside_the_cut(tmp_path):
    folder = tmp_path / "sample"
    shutil.copytree(SAMPLE, folder)
    out = with_front_end_ids(folder, 5)
    assert out.parent == tmp_path and (out / "mav0").resolve() == (folder / "mav0").resolve()
    before, after = read_tracks(folder / "tracks.csv"), read_tracks(out / "tracks.csv")
    np.testing.assert_array_equal(after.t_ns, before.t_ns)
    np.testing.assert_array_equal(after.feature_id, before.split_at_gaps(5).feature_id)
