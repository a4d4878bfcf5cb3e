"""vio_cli.studies.online: the online-estimate benchmarks' runner applies a config file as `vio optimize
--config` does (bench_vs_gtsam runs the paper circle with configs/optimize_local_map.yaml)."""

import shutil
from pathlib import Path

from vio_cli.studies.online import run_online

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
