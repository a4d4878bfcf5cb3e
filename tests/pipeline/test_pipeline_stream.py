"""pipeline.stream: the back end fed keyframe by keyframe keeps its estimate only where the files the
stages wrote hold exactly what it was given; its process's errors reach the caller as raised there.
(The streamed `vio run` against the staged one, byte for byte: test_pipeline_smoke.py.)"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.optimize import optimize
from vio_cli.imu.config import ImuConfig
from vio_cli.io.errors import InputError
from vio_cli.io.tracks import read_tracks
from vio_cli.pipeline.optimize import load_problem
from vio_cli.pipeline.preintegrate import KeyframeSchedule, run_preintegrate
from vio_cli.pipeline.stream import StreamedBackend, StreamedEstimate, StreamJob

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data"


@pytest.fixture(scope="module")
def sample_files(tmp_path_factory):
    """The sample's own (simulated) tracks.csv and its preintegrated intervals, as vio run --tracks has them."""
    pre = tmp_path_factory.mktemp("stream") / "preintegrated.npz"
    run_preintegrate(SAMPLE, pre, ImuConfig(), KeyframeSchedule(file=SAMPLE / "tracks.csv"))
    return pre, SAMPLE / "tracks.csv"


def _streamed(tracks, tmp_path) -> StreamedEstimate:
    estimate = StreamedEstimate(StreamJob(str(SAMPLE), str(tmp_path), ImuConfig(), OptimizeConfig()))
    for t in np.unique(tracks.t_ns):
        at = tracks.t_ns == t
        estimate.add(int(t), tracks.feature_id[at], tracks.uv[at])
    return estimate


def test_the_streamed_estimate_is_the_estimate_of_the_files(sample_files, tmp_path):
    pre, tracks_csv = sample_files
    tracks = read_tracks(tracks_csv)
    order = np.random.default_rng(0).permutation(len(tracks))  # a keyframe's rows in the front end's order
    streamed = _streamed(tracks.select(order), tmp_path)
    problem, _ = load_problem(SAMPLE, pre, tracks_csv, OptimizeConfig())
    res, ref = streamed.result_for(problem), optimize(problem, OptimizeConfig())
    assert streamed.given_up is None and len(res.t_ns) == len(ref.t_ns) == len(np.unique(tracks.t_ns))
    for name in ("t_ns", "R", "p", "v", "bias_gyro", "bias_acc", "pose_cov", "R_newest", "p_newest", "pose_cov_newest"):
        np.testing.assert_array_equal(getattr(res, name), getattr(ref, name), err_msg=name)


def test_rows_the_files_do_not_hold_make_it_estimate_again(sample_files, tmp_path):
    pre, tracks_csv = sample_files
    tracks = read_tracks(tracks_csv)
    moved = tracks.uv.copy()
    moved[100] += 1e-3  # a thousandth of a pixel: what the file says has the last word
    from vio_cli.data import Tracks

    streamed = _streamed(Tracks(tracks.t_ns, tracks.feature_id, moved), tmp_path)
    problem, _ = load_problem(SAMPLE, pre, tracks_csv, OptimizeConfig())
    assert streamed.result_for(problem) is None
    assert streamed.given_up == "tracks.csv differ from what was streamed"


def test_a_start_that_needs_the_tracks_is_not_streamed(sample_files, tmp_path):
    tracks = read_tracks(sample_files[1])
    job = StreamJob(str(SAMPLE), str(tmp_path), ImuConfig(), OptimizeConfig(init="visual-inertial"))
    streamed = StreamedEstimate(job)
    streamed.add(int(tracks.t_ns[0]), tracks.feature_id[:3], tracks.uv[:3])
    assert streamed.estimator is None and streamed.given_up == "the start (visual-inertial) needs the tracks"


def test_the_back_end_process_error_is_raised_as_it_was_raised_there(tmp_path):
    job = StreamJob(str(tmp_path / "nowhere"), str(tmp_path / "out"), ImuConfig(), OptimizeConfig())
    backend = StreamedBackend(job)
    with pytest.raises(InputError) as raised:
        backend.finish(tmp_path / "preintegrated.npz", tmp_path / "tracks.csv")
    assert str(tmp_path / "nowhere") in str(raised.value) and raised.value.exit_code == 2
    assert backend.process.returncode == 0  # it ended by itself
    assert not (tmp_path / "out").exists()


def test_a_back_end_process_that_dies_leaves_the_work_to_the_caller(tmp_path):
    backend = StreamedBackend(StreamJob(str(SAMPLE), str(tmp_path / "out"), ImuConfig(), OptimizeConfig()))
    backend.process.kill()
    backend.process.wait()
    assert backend.finish(tmp_path / "preintegrated.npz", tmp_path / "tracks.csv") is None


def test_a_stage_failing_between_the_front_end_and_the_back_end_stops_the_back_end(tmp_path, monkeypatch):
    from vio_cli.config import load_config
    from vio_cli.pipeline import preintegrate, stream
    from vio_cli.pipeline.config import PipelineConfig
    from vio_cli.pipeline.runner import run_pipeline

    started = []

    class Recorded(stream.StreamedBackend):
        def __init__(self, job):
            super().__init__(job)
            started.append(self)

    def refuse(*args, **kwargs):
        raise InputError("imu0/data.csv", "refused for the test")

    monkeypatch.setattr(stream, "STREAM_MIN_FRAMES", 0)
    monkeypatch.setattr(stream, "StreamedBackend", Recorded)
    monkeypatch.setattr(preintegrate, "run_preintegrate", refuse)
    config = REPO / "configs" / "pipeline.yaml"
    with pytest.raises(InputError, match="refused for the test"):
        run_pipeline(SAMPLE, tmp_path / "out", load_config(PipelineConfig, config, []), config.parent)
    assert len(started) == 1 and started[0].process.returncode == 0  # it ended at the end of its input
    assert not (tmp_path / "out" / "trajectory.tum").exists()


def test_rows_as_written_are_the_rows_read_back_from_the_file(tmp_path):
    from vio_cli.data import Tracks
    from vio_cli.io.tracks import as_written, write_tracks

    rng = np.random.default_rng(5)
    t = np.repeat(np.array([10, 20, 30], np.int64), 40)
    ids = np.concatenate([rng.permutation(40) for _ in range(3)]).astype(np.int64)  # the front end's order
    tracks = Tracks(t, ids, rng.uniform(-50, 800, (len(t), 2)))
    write_tracks(tmp_path / "tracks.csv", tracks)
    back, written = read_tracks(tmp_path / "tracks.csv"), as_written(tracks)
    for name in ("t_ns", "feature_id", "uv", "camera_id"):
        np.testing.assert_array_equal(getattr(written, name), getattr(back, name), err_msg=name)


def test_the_back_end_process_does_its_imports_and_numbas_first_dispatch_before_its_job(tmp_path):
    """serve() warms up before it reads its job, while the parent still starts its front end: in a fresh
    interpreter, warm_up() leaves gtsam, the back end and numba's typing registries (loaded by the first
    call of any kernel) in place."""
    import subprocess
    import sys

    modules = ("gtsam", "vio_cli.backend.optimize", "vio_cli.pipeline.optimize", "numba.np.arraymath")
    code = (f"import sys; from vio_cli.pipeline.stream import warm_up; m = {modules!r}; "
            "before = [x in sys.modules for x in m]; warm_up(); print(before, [x in sys.modules for x in m])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True)
    assert done.stdout.split() and done.stdout.strip() == f"{[False] * 4} {[True] * 4}"
