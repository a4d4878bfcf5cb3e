"""The front end on what real recordings throw at it: frames sent twice, text overlays burnt into the
video, blurred frames, large images, exposure changes; and on the real handheld phone recording."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from vio_cli.cli.main import cli
from vio_cli.config import load_config
from vio_cli.frontend.config import FrontendConfig, ImageConfig
from vio_cli.frontend.keyframes import parallax_deg
from vio_cli.frontend.preprocess import normalize_local_contrast, processing_downscale
from vio_cli.frontend.tracker import FeatureTracker
from vio_cli.geometry import so3
from vio_cli.geometry.camera import CameraModel
from vio_cli.geometry.kabsch import kabsch
from vio_cli.io.dataset import open_dataset
from vio_cli.io.images import decode_image, list_frames
from vio_cli.pipeline.track import track_dataset

TEXT, TEXT_ORIGIN, FONT, SCALE, THICKNESS = "using droidcam.app", (40, 40), cv2.FONT_HERSHEY_SIMPLEX, 0.8, 2
(_w, _h), _base = cv2.getTextSize(TEXT, FONT, SCALE, THICKNESS)
OVERLAY = (TEXT_ORIGIN[0], TEXT_ORIGIN[1] - _h, TEXT_ORIGIN[0] + _w, TEXT_ORIGIN[1] + _base)  # the text's box
PHONE_OVERLAY = (75, 18, 318, 52)  # the phone recording's "using droidcam.app"


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """3 s of the paper's circle, rendered (photographic texture, 376x240 for speed)."""
    out = tmp_path_factory.mktemp("sim") / "circle"
    res = CliRunner().invoke(cli, ["simulate", "-o", str(out), "--render", "--duration", "3",
                                   "--set", "render.texture=photographic", "--set", "camera.resolution=[376,240]",
                                   "--set", "camera.focal_length=160"])
    assert res.exit_code == 0, res.output
    return out


def _frames(dataset):
    frames = list_frames(open_dataset(dataset).camera_frames())
    return frames.t_ns, [decode_image(p) for p in frames.paths]


def _run(camera, config, times, images):
    tracker = FeatureTracker(camera, config)
    return tracker, [tracker.process(int(t), im, None) for t, im in zip(times, images)]


def test_a_frame_sent_twice_is_skipped(rendered):
    camera = CameraModel.from_sensor(open_dataset(rendered).camera_sensor())
    times, images = _frames(rendered)
    # frame 5 sent again, with its own (later) timestamp, as the phone app does
    times = np.concatenate([times[:6], [times[5] + 20_000_000], times[6:20] + 20_000_000])
    images = images[:6] + [images[5].copy()] + images[6:20]
    cfg = load_config(FrontendConfig, None, ["tracking.use_gyro=false"])
    _, reports = _run(camera, cfg, times, images)
    assert [r.stats.repeated for r in reports].count(True) == 1 and reports[6].stats.repeated
    assert len(reports[6].feature_id) == 0 and not reports[6].stats.is_keyframe
    # the frame after the repeat is tracked from the last processed one: its tracks continue
    assert len(np.intersect1d(reports[5].feature_id, reports[7].feature_id)) >= 0.8 * len(reports[5].feature_id)
    # a camera that really stands still (a noise-free render of one) keeps its keyframe cadence
    cfg = load_config(FrontendConfig, None, ["tracking.use_gyro=false", "keyframes.still_max_time_gap_s=0.2"])
    still = [images[0]] * 12
    _, reports = _run(camera, cfg, times[:12], still)
    assert sum(r.stats.is_keyframe for r in reports) >= 2


def test_text_overlay_never_reaches_tracks_csv(rendered, tmp_path):
    ds = tmp_path / "overlay"
    src = rendered / "mav0"
    for part in ("imu0", "state_groundtruth_estimate0"):
        (ds / "mav0" / part).mkdir(parents=True)
        for f in (src / part).iterdir():
            (ds / "mav0" / part / f.name).write_bytes(f.read_bytes())
    (ds / "mav0" / "cam0" / "data").mkdir(parents=True)
    for f in ("data.csv", "sensor.yaml"):
        (ds / "mav0" / "cam0" / f).write_bytes((src / "cam0" / f).read_bytes())
    for png in (src / "cam0" / "data").iterdir():
        image = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
        cv2.putText(image, TEXT, TEXT_ORIGIN, FONT, SCALE, 255, THICKNESS)
        cv2.imwrite(str(ds / "mav0" / "cam0" / "data" / png.name), image)
    camera = CameraModel.from_sensor(open_dataset(ds).camera_sensor())
    for sets in ([], ["tracking.use_gyro=false"]):
        result = track_dataset(ds, load_config(FrontendConfig, None, sets))
        raw = camera.distort(result.tracks.uv)
        u0, v0, u1, v1 = OVERLAY
        inside = (raw[:, 0] > u0) & (raw[:, 0] < u1) & (raw[:, 1] > v0) & (raw[:, 1] < v1)
        assert inside.sum() == 0, sets
        assert len(np.unique(result.tracks.feature_id)) >= 60  # the rest of the image still tracks
    # with the check off, the overlay's corners do become tracks (the test would catch a regression)
    result = track_dataset(ds, load_config(FrontendConfig, None, ["tracking.static_scene_motion_px=0"]))
    raw = camera.distort(result.tracks.uv)
    assert ((raw[:, 0] > u0) & (raw[:, 0] < u1) & (raw[:, 1] > v0) & (raw[:, 1] < v1)).sum() > 0


def test_a_blurred_frame_does_not_end_the_tracks(rendered):
    camera = CameraModel.from_sensor(open_dataset(rendered).camera_sensor())
    times, images = _frames(rendered)
    times, images = times[:16], list(images[:16])
    images[8] = cv2.blur(images[8], (15, 15))  # a frame smeared by a fast turn
    survived = {}
    for lost in (0, 2):
        cfg = load_config(FrontendConfig, None, ["tracking.use_gyro=false", f"tracking.max_lost_frames={lost}",
                                                 "keyframes.max_time_gap_s=10", "keyframes.min_tracked_fraction=0"])
        _, reports = _run(camera, cfg, times, images)
        survived[lost] = len(np.intersect1d(reports[7].feature_id, reports[9].feature_id)) / len(reports[7].feature_id)
        assert reports[8].stats.new == 0  # nothing is detected on the blurred frame
    assert survived[0] < 0.5 and survived[2] > 0.8, survived


def test_large_images_are_tracked_subsampled_with_full_resolution_output(rendered):
    sensor = open_dataset(rendered).camera_sensor()
    camera = CameraModel.from_sensor(sensor)
    assert processing_downscale(1920, ImageConfig()) == 4 and processing_downscale(752, ImageConfig()) == 1
    assert processing_downscale(1280, ImageConfig(max_width_px=0)) == 1
    times, images = _frames(rendered)
    big = CameraModel(K=np.diag([2.0, 2.0, 1.0]) @ camera.K + np.array([[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]]),
                      distortion_model=camera.distortion_model, distortion=camera.distortion,
                      resolution=(2 * camera.width, 2 * camera.height))
    up = [cv2.resize(im, big.resolution, interpolation=cv2.INTER_LINEAR) for im in images[:8]]
    # one keyframe (the first): the features detected there, tracked
    one = ["tracking.use_gyro=false", "keyframes.max_time_gap_s=3"]
    tracker, reports = _run(big, load_config(FrontendConfig, None, [*one, "image.max_width_px=400"]), times[:8], up)
    assert tracker.preprocessor.downscale == 2 and reports[0].image.shape == images[0].shape
    # the same features as at the original size, at twice the coordinates (pixel centres: 2u + 0.5)
    _, small = _run(camera, load_config(FrontendConfig, None, one), times[:8], images[:8])
    a, b = small[-1].raw_uv, reports[-1].raw_uv
    d = np.linalg.norm((2 * a + 0.5)[:, None, :] - b[None, :, :], axis=2).min(axis=1)
    same = d < 3.0  # detection on the two images picks partly different corners
    assert same.mean() > 0.5 and np.median(d[same]) < 0.5


def test_rotation_fit_and_parallax_in_degrees():
    rng = np.random.default_rng(0)
    f1 = rng.normal(size=(50, 3)) + [0, 0, 4]
    f1 /= np.linalg.norm(f1, axis=1, keepdims=True)
    R_C1C2 = so3.exp(np.array([0.05, -0.1, 0.02]))
    f2 = f1 @ R_C1C2  # a pure rotation: rows R_C2C1 f1
    np.testing.assert_allclose(kabsch(f2, f1), R_C1C2, atol=1e-12)
    assert parallax_deg(f1, f2, R_C1C2) < 1e-6
    # a translation's parallax is what remains once the rotation is taken out
    X = f1 * rng.uniform(2, 6, (50, 1))
    g = X - [0.3, 0, 0]
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    assert parallax_deg(f1, g, np.eye(3)) > 1.0
    assert parallax_deg(f1, g, kabsch(g, f1)) < parallax_deg(f1, g, np.eye(3))


def test_local_contrast_normalisation_undoes_a_gain():
    rng = np.random.default_rng(1)
    image = cv2.GaussianBlur(rng.uniform(40, 160, (120, 160)).astype(np.float32), (0, 0), 2).astype(np.uint8)
    brighter = np.clip(image.astype(np.float32) * 1.4 + 10, 0, 255).astype(np.uint8)
    a, b = normalize_local_contrast(image, 8), normalize_local_contrast(brighter, 8)
    assert np.median(np.abs(a.astype(int) - b.astype(int))) <= 1
    assert np.median(np.abs(image.astype(int) - brighter.astype(int))) > 20


def test_phone_recording(phone_handheld_desk):
    """The real handheld phone recording without its (unknown) camera-IMU rotation: frames sent twice
    skipped, the overlay kept out, keyframes at most one in three frames (its IMU does not turn with the
    camera: no IMU interval sets their cadence, parallax and track loss do, a keyframe at least every
    still_max_time_gap_s, a skipped repeat delaying one), tracks consistent between keyframes
    (benchmarks/bench_frontend_phone.py has the figures against an OpenCV reference)."""
    ds = open_dataset(phone_handheld_desk)
    camera = CameraModel.from_sensor(ds.camera_sensor())
    cfg = load_config(FrontendConfig, None, ["tracking.use_gyro=false"])
    result = track_dataset(ds, cfg, record_all_frames=True)
    _, images = _frames(phone_handheld_desk)
    repeats = sum(np.array_equal(a, b) for a, b in zip(images[:-1], images[1:]))
    stats = result.stats
    assert repeats == 37 and int(stats.repeated.sum()) == repeats
    period = np.median(np.diff(stats.t_ns)) * 1e-9
    gaps = np.diff(stats.t_ns[stats.is_keyframe]) * 1e-9
    assert stats.is_keyframe.sum() <= len(stats) / 3 and gaps.max() <= cfg.keyframes.still_max_time_gap_s + 2.5 * period
    raw = camera.distort(result.tracks.uv)
    u0, v0, u1, v1 = PHONE_OVERLAY
    assert (((raw[:, 0] > u0) & (raw[:, 0] < u1) & (raw[:, 1] > v0) & (raw[:, 1] < v1)).sum()) == 0
    _, per_track = np.unique(result.all_frames.feature_id, return_counts=True)
    assert per_track.mean() > 3.5  # the OpenCV reference of the benchmark: 3.0 on the distinct frames
    times = np.unique(result.tracks.t_ns)
    total = inliers = 0
    for a, b in zip(times[:-1], times[1:]):
        A, B = result.tracks.select(result.tracks.t_ns == a), result.tracks.select(result.tracks.t_ns == b)
        _, ia, ib = np.intersect1d(A.feature_id, B.feature_id, return_indices=True)
        if len(ia) >= 8:
            _, mask = cv2.findEssentialMat(A.uv[ia], B.uv[ib], camera.K, method=cv2.RANSAC, prob=0.999,
                                           threshold=1.0)
            total, inliers = total + len(ia), inliers + int(mask.sum())
    assert inliers / total >= 0.93


def test_a_gyro_that_does_not_explain_the_images_is_dropped(rendered):
    """A wrong cam0 T_BS rotation (a phone's is unknown): the gyro's prediction would mislead KLT,
    RANSAC and the parallax, so after a few turning frames the tracker warns and goes on without it."""
    from vio_cli.frontend.gyro import debias_gyro
    from vio_cli.frontend.tracker import track_sequence
    from vio_cli.io.images import iter_frames

    ds = open_dataset(rendered)
    sensor = ds.camera_sensor()
    camera = CameraModel.from_sensor(sensor)
    cfg = FrontendConfig()
    imu, _ = debias_gyro(ds.imu(), cfg)
    frames = list_frames(ds.camera_frames())
    runs = {}
    for name, R_BC in (("right", sensor.T_BS[:3, :3]), ("wrong", sensor.T_BS[:3, :3] @ so3.exp([0.0, 0.0, np.pi / 2]))):
        warnings: list[str] = []
        result = track_sequence(iter_frames(frames, sensor.resolution), camera, cfg, R_BC=R_BC, imu=imu,
                                frame_times_ns=frames.t_ns, warn=warnings.append)
        runs[name] = (result, warnings)
    assert runs["right"][0].gyro_rejected is None and not runs["right"][1]
    wrong, warnings = runs["wrong"]
    assert wrong.gyro_rejected is not None and len(warnings) == 1 and "vio calibrate" in warnings[0]
    # after it is dropped, the tracks are as good as those of a tracker never given the gyro
    plain = track_dataset(rendered, load_config(FrontendConfig, None, ["tracking.use_gyro=false"]))
    assert len(wrong.tracks) >= 0.8 * len(plain.tracks)


def test_the_forward_backward_check_is_left_out_once_the_images_confirm_the_gyro(rendered, monkeypatch):
    """tracking.forward_backward: frame to frame, the second KLT pass runs by default until GyroCheck has
    confirmed the gyro's rotation (a wrong one's predictions need it: a phone's IMU), then no more; a wrong
    T_BS rotation keeps it on throughout, as do `always` and the keyframe anchoring's own check."""
    from vio_cli.frontend import anchoring, klt
    from vio_cli.frontend.gyro import debias_gyro
    from vio_cli.frontend.tracker import track_sequence
    from vio_cli.io.images import iter_frames

    checks: list[float] = []
    plain = klt.KltTracker.klt

    def recorded(self, template, image, p0, guess, win, levels, forward_backward_px):
        if (win, levels) != (anchoring.ANCHOR_WIN_SIZE, anchoring.ANCHOR_LEVELS):  # frame to frame
            checks.append(forward_backward_px)
        return plain(self, template, image, p0, guess, win, levels, forward_backward_px)

    monkeypatch.setattr(klt.KltTracker, "klt", recorded)
    ds = open_dataset(rendered)
    sensor = ds.camera_sensor()
    camera = CameraModel.from_sensor(sensor)
    frames = list_frames(ds.camera_frames())
    wrong = sensor.T_BS[:3, :3] @ so3.exp([0.0, 0.0, np.pi / 2])
    runs = {}
    for name, mode, R_BC in (("default", "unless-gyro-confirmed", sensor.T_BS[:3, :3]),
                             ("always", "always", sensor.T_BS[:3, :3]),
                             ("wrong gyro", "unless-gyro-confirmed", wrong)):
        cfg = load_config(FrontendConfig, None, [f"tracking.forward_backward={mode}"])
        imu, _ = debias_gyro(ds.imu(), cfg)
        checks.clear()
        track_sequence(iter_frames(frames, sensor.resolution), camera, cfg, R_BC=R_BC, imu=imu,
                       frame_times_ns=frames.t_ns, warn=lambda _: None)
        runs[name] = list(checks)
    default = runs["default"]
    confirmed_at = default.index(0.0)  # after the 10 turning frames of GyroCheck
    assert confirmed_at >= 10 and set(default[:confirmed_at]) == {1.0} and set(default[confirmed_at:]) == {0.0}
    assert len(default) - confirmed_at >= len(default) / 2
    assert set(runs["always"]) == {1.0} and set(runs["wrong gyro"]) == {1.0}
    assert FrontendConfig().tracking.forward_backward == "unless-gyro-confirmed"
