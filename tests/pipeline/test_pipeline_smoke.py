"""`vio run` on sample_data/: the README's main job, end to end, with an accuracy bound.

The bound is set from measured values: the committed sample (2 s standing still, then 15 s of the
paper's circle, 14.3 m, rendered at 376x240) gives ATE (posyaw) 0.045 m and 0.201 deg through
track -> preintegrate -> optimize -> evaluate, with `init: auto` taking the static initialisation
(0.074 m and 0.161 deg from the ground truth). With the front end's keyframes every 0.2 s while moving
(76 keyframes instead of 52) the back end loses 1.5 % of scale on this low-excitation circle
(sim3 ATE 0.006 m; it was 0.0198 m posyaw before), as it does on the simulator's own tracks at 5 Hz
(0.40 m, against 0.11 m at 2.5 Hz): a back-end matter, not the front end's. The
bounds leave room for platform differences; a wrong noise model, a broken factor or a front-end
regression moves the ATE far past them (see the tests below).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data"
ATE_BOUND_M = 0.06  # measured 0.045 m: still start, init auto -> static (0.0198 m with sparser keyframes)
ROT_BOUND_DEG = 0.3  # measured 0.201 deg (gravity from the still accelerometer); 0.244 deg with sparser keyframes


def vio(*args, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vio_cli.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=REPO, **kw)


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sample_run")
    res = vio("run", SAMPLE, "-o", out, "--config", REPO / "configs" / "pipeline.yaml")
    assert res.returncode == 0, res.stderr[-3000:]
    return out


def _metrics(out: Path) -> dict:
    return json.loads((out / "evaluation" / "metrics.json").read_text())


def test_sample_pipeline_accuracy_within_measured_bound(sample_run):
    m = _metrics(sample_run)
    assert m["alignment"] == "posyaw"
    assert m["num_poses"] >= 25
    assert 14.0 < m["path_length_m"] < 16.5
    assert m["ate_trans_rmse_m"] < ATE_BOUND_M
    assert m["ate_rot_rmse_deg"] < ROT_BOUND_DEG
    # the real-time estimate (trajectory_newest.tum) too: measured 0.60 % of the path, its largest error 0.78 %
    # (8.9 % and 14 % before the relinearisation after a moved update); the health check never failed
    assert m["realtime"]["ate_percent_of_path"] < 0.8 and m["realtime"]["ate_max_percent_of_path"] < 1.2
    health = yaml.safe_load((sample_run / "run.yaml").read_text())["health"]
    assert health["failed_updates"] == 0 and health["final_consistent"]
    # every stage's files are where the single commands put them
    for name in ("tracks.csv", "frontend_stats.csv", "preintegrated.npz", "trajectory.tum", "states.csv",
                 "covariance.csv", "timing.csv", "run.yaml"):
        assert (sample_run / name).stat().st_size > 0, name


def test_second_run_does_no_work_and_says_so(sample_run):
    before = {p: p.stat().st_mtime_ns for p in sample_run.rglob("*") if p.is_file()}
    res = vio("run", SAMPLE, "-o", sample_run, "--config", REPO / "configs" / "pipeline.yaml")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "nothing to do" in res.stderr
    assert res.stderr.count("up to date, skipped") == 4
    after = {p: p.stat().st_mtime_ns for p in sample_run.rglob("*") if p.is_file()}
    assert after == before


def _temp_leftovers(folder: Path) -> list[Path]:
    # atomic_output's temporaries are hidden files named .<target>.<random><suffix>
    return [p for p in folder.rglob(".*") if p.is_file() and p.parent.name != ".vio-run"]


@pytest.mark.slow
def test_interrupted_run_leaves_no_partial_file_and_resumes(sample_run, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "vio_cli.cli", "run", str(SAMPLE), "-o", str(out), "--config",
           str(REPO / "configs" / "pipeline.yaml")]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out / "tracks.csv").exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    time.sleep(0.05)  # now inside a later stage (or done, on a fast machine)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    if proc.returncode != 0:
        assert proc.returncode == 143, err[-2000:]  # 128 + SIGTERM
        assert "interrupted" in err
    assert _temp_leftovers(out) == []
    # every file present is complete: the stage outputs parse
    if (out / "tracks.csv").exists():
        assert (out / "tracks.csv").read_text().endswith("\n")
    res = vio("run", SAMPLE, "-o", out, "--config", REPO / "configs" / "pipeline.yaml")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "track: up to date, skipped" in res.stderr
    m, ref = _metrics(out), _metrics(sample_run)
    assert m["ate_trans_rmse_m"] == pytest.approx(ref["ate_trans_rmse_m"], rel=1e-6)


def _read_mcap(path: Path):
    """Every message of an MCAP file decoded as Foxglove would: protobuf from the schema embedded in the file
    (mcap-protobuf-support builds the classes from it), JSON as JSON. topic -> [(log time, message)], and
    topic -> schema name."""
    from mcap.decoder import DecoderFactory
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoders

    class JsonDecoders(DecoderFactory):
        def decoder_for(self, message_encoding, schema):
            return json.loads if message_encoding == "json" and schema.encoding == "jsonschema" else None

    topics, schemas = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoders(), JsonDecoders()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            topics.setdefault(channel.topic, []).append((message.log_time, decoded))
            schemas[channel.topic] = schema.name
    return topics, schemas


def _xyz(v) -> list[float]:
    return [v.x, v.y, v.z]


def test_mcap_of_the_sample_run_decodes_into_its_files(sample_run, tmp_path):
    import numpy as np

    from vio_cli.geometry.camera import CameraModel
    from vio_cli.geometry.quaternion import quat_wxyz_to_rotation
    from vio_cli.io.dataset import open_dataset
    from vio_cli.io.frontend_stats import read_frontend_stats
    from vio_cli.io.landmarks import read_landmarks_csv
    from vio_cli.io.optimize_outputs import read_covariance_csv, read_timing_csv
    from vio_cli.io.tracks import read_tracks
    from vio_cli.io.tum import read_tum

    out = tmp_path / "run.mcap"
    res = vio("convert", sample_run, "--to", "bag", "--storage", "mcap", "--dataset", SAMPLE, "-o", out)
    assert res.returncode == 0, res.stderr[-2000:]
    topics, schemas = _read_mcap(out)
    assert schemas == {
        "/vio/trajectory": "foxglove.PosesInFrame", "/vio/trajectory_newest": "foxglove.PosesInFrame",
        "/groundtruth/path": "foxglove.PosesInFrame", "/vio/keyframe": "foxglove.PoseInFrame",
        "/tf": "foxglove.FrameTransform", "/cam0/image": "foxglove.CompressedImage",
        "/cam0/features": "foxglove.ImageAnnotations", "/vio/local_map": "foxglove.PointCloud",
        "/groundtruth/landmarks": "foxglove.PointCloud", "/vio/position_uncertainty": "foxglove.SceneUpdate",
        "/vio/position_sigma": "vio.PositionSigma", "/vio/update_time": "vio.UpdateTime"}
    traj, newest = read_tum(sample_run / "trajectory.tum"), read_tum(sample_run / "trajectory_newest.tum")
    tracks = read_tracks(sample_run / "tracks.csv")
    keyframes = np.unique(tracks.t_ns)
    gt = open_dataset(SAMPLE).groundtruth()
    # the paths: every pose of the files, in order
    for topic, expected in (("/vio/trajectory", traj), ("/vio/trajectory_newest", newest)):
        (_, path), = topics[topic]
        assert path.frame_id == "world" and len(path.poses) == len(expected)
        np.testing.assert_allclose([_xyz(p.position) for p in path.poses], expected.p, atol=1e-12)
        q = np.array([[p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z] for p in path.poses])
        np.testing.assert_allclose(quat_wxyz_to_rotation(q), expected.R, atol=1e-9)
    (_, gt_path), = topics["/groundtruth/path"]
    assert gt_path.frame_id == "groundtruth"
    np.testing.assert_allclose([_xyz(p.position) for p in gt_path.poses], gt.p, atol=1e-12)
    # a keyframe pose, a tracked image and a local map at each keyframe of tracks.csv
    assert len(traj) == len(keyframes) > 50  # 76 (the keyframe policy: every 0.2 s while moving)
    for topic in ("/vio/keyframe", "/cam0/image", "/cam0/features", "/vio/local_map",
                  "/vio/position_uncertainty", "/vio/position_sigma"):
        assert [t for t, _ in topics[topic]] == keyframes.tolist(), topic
    frames = open_dataset(SAMPLE).camera_frames()
    t, image = topics["/cam0/image"][10]
    assert image.format == "png" and image.frame_id == "cam0"
    assert image.data == (frames.folder / frames.filenames[list(frames.t_ns).index(t)]).read_bytes()
    # the features: where tracks.csv says, in the recorded (distorted) image; new ones in another colour
    camera = CameraModel.from_sensor(open_dataset(SAMPLE).camera_sensor())
    stats = read_frontend_stats(sample_run / "frontend_stats.csv")
    seen: set[int] = set()
    for (t, drawn), kf in zip(topics["/cam0/features"], keyframes):
        assert t == kf
        rows = tracks.t_ns == kf
        (points,), (text,) = drawn.points, drawn.texts
        uv = np.array([[p.x, p.y] for p in points.points])
        np.testing.assert_allclose(camera.undistort(uv), tracks.uv[rows], atol=1e-3)
        new = [int(i) not in seen for i in tracks.feature_id[rows]]
        seen.update(tracks.feature_id[rows].tolist())
        colours = [(c.r, c.g, c.b) for c in points.outline_colors]
        assert len(set(colours)) == (1 if all(new) or not any(new) else 2)
        assert [c == colours[new.index(True)] for c in colours] == new if any(new) else True
        rejected = int(stats.rejected[list(stats.t_ns).index(kf)])
        assert text.text == f"{kf}  tracked {len(new) - sum(new)}  new {sum(new)}  rejected {rejected}"
    # the local map: the landmarks (landmarks.csv) of the features seen at the keyframe
    landmarks = read_landmarks_csv(SAMPLE / "landmarks.csv")
    (_, cloud), = topics["/groundtruth/landmarks"]
    assert cloud.point_stride == 12 and len(cloud.data) == 12 * len(landmarks)
    t, local = topics["/vio/local_map"][20]
    ids = np.unique(tracks.feature_id[tracks.t_ns == t] % len(landmarks))
    np.testing.assert_allclose(np.frombuffer(local.data, "<f4").reshape(-1, 3), landmarks[ids], rtol=1e-6)
    # the uncertainty: covariance.csv's position block in the world frame (R Sigma R^T), 1-sigma and 3-sigma
    cov = read_covariance_csv(sample_run / "covariance.csv")
    for k in (0, 25, 51):
        c = newest.R[k] @ cov.cov[k, 3:, 3:] @ newest.R[k].T
        sigma = topics["/vio/position_sigma"][k][1]
        np.testing.assert_allclose([sigma["x_m"], sigma["y_m"], sigma["z_m"]], np.sqrt(np.diag(c)), rtol=1e-9)
        sphere = topics["/vio/position_uncertainty"][k][1].entities[0].spheres[0]
        np.testing.assert_allclose(sorted(_xyz(sphere.size)), 6 * np.sqrt(np.linalg.eigvalsh(c)), rtol=1e-6)
        np.testing.assert_allclose(_xyz(sphere.pose.position), newest.p[k], atol=1e-12)
    # the update times for the Plot panel, and the frames: the evaluation's alignment, T_BS, the body
    timing = read_timing_csv(sample_run / "timing.csv")
    assert [m["update_ms"] for _, m in topics["/vio/update_time"]] == pytest.approx(timing.update_ms.tolist())
    transforms = {(m.parent_frame_id, m.child_frame_id) for _, m in topics["/tf"]}
    assert transforms == {("groundtruth", "world"), ("imu", "cam0"), ("world", "imu")}
    align = _metrics(sample_run)["alignment_transform"]
    first = next(m for _, m in topics["/tf"] if m.child_frame_id == "world")
    np.testing.assert_allclose(_xyz(first.translation), align["translation_m"], atol=1e-12)
    log_times = [t for messages in topics.values() for t, _ in messages]
    assert min(log_times) == gt.t_ns[0]
    assert f"vio convert: {sum(len(m) for m in topics.values())} messages" in res.stderr


def test_mcap_bad_requests_are_one_line(sample_run, tmp_path):
    res = vio("convert", sample_run, "--to", "bag", "--dataset", SAMPLE, "-o", tmp_path / "x.bag")
    assert res.returncode == 2 and "--dataset" in res.stderr and "--storage mcap" in res.stderr, res.stderr
    (tmp_path / "there.mcap").write_bytes(b"mine")
    res = vio("convert", sample_run, "--to", "bag", "--storage", "mcap", "--dataset", SAMPLE, "-o",
              tmp_path / "there.mcap")
    assert res.returncode == 2 and "there.mcap: exists already" in res.stderr, res.stderr
    assert (tmp_path / "there.mcap").read_bytes() == b"mine" and sorted(tmp_path.iterdir()) == [tmp_path / "there.mcap"]


def test_a_streamed_run_writes_the_files_of_the_stages_run_one_after_the_other(sample_run, tmp_path, monkeypatch):
    """vio run streams keyframes into a back end in a second process (pipeline.stream) on sequences of
    STREAM_MIN_FRAMES frames or more; the sample is shorter, so the bound is lowered here. Every file but the
    wall-clock ones is byte for byte that of the sample run, whose stages ran one after the other, and the
    back end used what it estimated beside the front end (not a re-run from the files)."""
    from vio_cli.config import load_config
    from vio_cli.pipeline import stream
    from vio_cli.pipeline.config import PipelineConfig
    from vio_cli.pipeline.runner import run_pipeline

    assert len(list((SAMPLE / "mav0" / "cam0" / "data").iterdir())) < stream.STREAM_MIN_FRAMES  # sample_run: staged
    monkeypatch.setattr(stream, "STREAM_MIN_FRAMES", 0)
    said: list[str] = []
    config = REPO / "configs" / "pipeline.yaml"
    run_pipeline(SAMPLE, tmp_path, load_config(PipelineConfig, config, []), config.parent, announce=said.append)
    assert any(line.startswith("optimize:") and line.endswith("estimated beside the front end") for line in said), said
    wall_clock = {"timing.csv", "frontend_timing.csv"}
    files = sorted(p.name for p in sample_run.iterdir() if p.is_file() and p.name not in wall_clock)
    assert "trajectory_newest.tum" in files and "run.yaml" in files
    for name in files:
        assert (tmp_path / name).read_bytes() == (sample_run / name).read_bytes(), name
