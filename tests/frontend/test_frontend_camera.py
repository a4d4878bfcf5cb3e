"""Camera models, gyro rotations, 2-point RANSAC and detection of the front end (fast unit tests)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from vio_cli.data import ImuSamples
from vio_cli.frontend.config import DetectionConfig, OutlierConfig
from vio_cli.frontend.detection import FeatureDetector, grid_cell_index
from vio_cli.frontend.gyro import body_orientations, camera_rotations_between, still_start_gyro_bias
from vio_cli.frontend.outliers import epipolar_line_distance, five_point_ransac, two_point_ransac
from vio_cli.geometry import so3
from vio_cli.geometry.camera import CameraModel
from vio_cli.io.dataset import open_dataset

REPO = Path(__file__).resolve().parents[2]


def _pixel_grid(camera: CameraModel, step: int = 16) -> np.ndarray:
    w, h = camera.resolution
    u, v = np.meshgrid(np.arange(0, w, step, dtype=float), np.arange(0, h, step, dtype=float))
    return np.column_stack([u.ravel(), v.ravel()])


@pytest.fixture
def euroc_camera(euroc_v1_01_static) -> CameraModel:
    return CameraModel.from_sensor(open_dataset(euroc_v1_01_static).camera_sensor())


def test_radtan_round_trip_and_opencv_agreement(euroc_camera):
    cam = euroc_camera
    assert cam.distortion_model == "radial-tangential"
    raw = _pixel_grid(cam)  # every 16th pixel of the real 752x480 image, corners included
    und = cam.undistort(raw)
    # distort is the exact inverse over the whole image, including the corners (k1 = -0.28)
    assert np.abs(cam.distort(und) - raw).max() < 1e-6
    assert np.abs(cam.undistort(cam.distort(und)) - und).max() < 1e-6
    # distort agrees with OpenCV's own projection of the normalized points
    xy1 = np.column_stack([(und - cam.K[:2, 2]) / np.diag(cam.K)[:2], np.ones(len(und))])
    proj, _ = cv2.projectPoints(xy1, np.zeros(3), np.zeros(3), cam.K, cam.distortion)
    assert np.abs(proj.reshape(-1, 2) - cam.distort(und)).max() < 1e-6
    # and undistort with cv2.undistortPoints (default 5 iterations): identical in the image centre,
    # within 1 px in the corners, where the default leaves that error and ours converges
    ref = cv2.undistortPoints(raw.reshape(-1, 1, 2), cam.K, cam.distortion, P=cam.K).reshape(-1, 2)
    r = np.linalg.norm(raw - cam.K[:2, 2], axis=1)
    assert np.abs(ref - und)[r < 150].max() < 1e-3
    assert np.abs(ref - und).max() < 1.0
    # undistortion moves the corner pixels outward by tens of pixels (barrel distortion handled)
    corner = cam.undistort(np.array([[0.0, 0.0]]))[0]
    assert corner[0] < -20 and corner[1] < -15


def test_equidistant_round_trip_and_opencv_agreement():
    # TUM-VI cam0 calibration (512x512 fisheye, equidistant model)
    K = np.array([[190.97847715128717, 0, 254.93170605935475], [0, 190.9733070521226, 256.8974428996504], [0, 0, 1]])
    D = np.array([0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182])
    cam = CameraModel(K=K, distortion_model="equidistant", distortion=D, resolution=(512, 512))
    raw = _pixel_grid(cam)
    raw = raw[np.linalg.norm(raw - K[:2, 2], axis=1) < 240]  # the fisheye's image circle
    und = cam.undistort(raw)
    assert np.abs(cam.distort(und) - raw).max() < 1e-4
    ref = cv2.fisheye.undistortPoints(raw.reshape(-1, 1, 2), K, D, P=K).reshape(-1, 2)
    assert np.abs(ref - und).max() < 1e-3
    xyz = np.column_stack([(und - K[:2, 2]) / np.diag(K)[:2], np.ones(len(und))]).reshape(-1, 1, 3)
    proj, _ = cv2.fisheye.projectPoints(xyz, np.zeros(3), np.zeros(3), K, D)
    assert np.abs(proj.reshape(-1, 2) - cam.distort(und)).max() < 1e-6


def test_infinite_homography_matches_projection(euroc_camera):
    cam = euroc_camera
    rng = np.random.default_rng(1)
    p_C1 = np.column_stack([rng.uniform(-2, 2, (50, 2)), rng.uniform(3, 6, 50)]) * 1e4  # very far points
    R_C1C2 = so3.exp(np.array([0.03, -0.05, 0.02]))
    uv1, _ = cam.project(p_C1)
    uv2, _ = cam.project(p_C1 @ R_C1C2)  # p_C2 = R_C1C2^T p_C1
    assert np.abs(cam.rotate_undistorted(uv1, R_C1C2) - uv2).max() < 1e-6


def test_gyro_integration_constant_rate_and_extrinsics():
    w = np.array([0.3, -0.5, 1.2])
    t_ns = np.arange(0, 2_000_000_001, 5_000_000, dtype=np.int64)  # 200 Hz, 2 s
    imu = ImuSamples(t_ns, np.tile(w, (len(t_ns), 1)), np.zeros((len(t_ns), 3)))
    frames = np.array([12_345_678, 62_345_678, 1_987_654_321], dtype=np.int64)
    R = body_orientations(imu, frames)
    for k, t in enumerate(frames):
        assert np.abs(R[0].T @ R[k] - so3.exp(w * (t - frames[0]) * 1e-9)).max() < 1e-9
    R_BC = so3.exp(np.array([0.1, 1.4, -0.3]))
    R_C = camera_rotations_between(R, R_BC)
    expected = R_BC.T @ so3.exp(w * 0.05) @ R_BC
    assert np.abs(R_C[0] - expected).max() < 1e-9
    # outside the IMU's span: no prediction
    assert np.isnan(body_orientations(imu, np.array([3_000_000_000]))).all()


def test_still_start_gyro_bias_real_imu(euroc_v1_01_static):
    imu = open_dataset(euroc_v1_01_static).imu()
    bias = still_start_gyro_bias(imu)
    # the standing MAV's gyro (rotors spinning: 0.08 rad/s of vibration) averages to its bias,
    # EuRoC's V1_01 ground-truth bias is about (-0.002, 0.021, 0.077) rad/s
    assert bias is not None and np.abs(bias - [-0.002, 0.021, 0.077]).max() < 0.003
    moving = ImuSamples(imu.t_ns, imu.gyro + np.sin(np.arange(len(imu))[:, None] * 0.01) * 0.5, imu.acc)
    assert still_start_gyro_bias(moving) is None


def _two_view_scene(rng, n=120, outlier_fraction=0.3):
    K = np.array([[458.0, 0, 367.0], [0, 457.0, 248.0], [0, 0, 1]])
    cam = CameraModel(K=K, distortion_model="none", distortion=np.zeros(4), resolution=(752, 480))
    p_C1 = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(4, 10, n)])
    R_C1C2 = so3.exp(np.array([0.02, -0.04, 0.01]))
    t_C1C2 = np.array([0.15, 0.02, 0.05])  # camera 2 in camera 1
    p_C2 = (p_C1 - t_C1C2) @ R_C1C2
    uv1, uv2 = cam.project(p_C1)[0], cam.project(p_C2)[0] + rng.normal(0, 0.2, (n, 2))
    bad = rng.choice(n, int(outlier_fraction * n), replace=False)
    uv2[bad] += rng.uniform(5, 30, (len(bad), 2)) * rng.choice([-1, 1], (len(bad), 2))
    # an outlier displaced along its epipolar line is undetectable by any two-view test: the
    # ground truth of "must be rejected" is a true epipolar distance above 3 px
    g, f2 = cam.bearings(uv1) @ R_C1C2, cam.bearings(uv2)
    true_distance = epipolar_line_distance((t_C1C2 @ R_C1C2)[None], g, f2)[0] * K[0, 0]
    truth = np.ones(n, bool)
    truth[bad] = False
    gross = ~truth & (true_distance > 3.0)
    assert gross.sum() > 0.8 * len(bad)
    return cam, uv1, uv2, R_C1C2, truth, gross


def test_two_point_ransac_finds_outliers():
    rng = np.random.default_rng(7)
    cam, uv1, uv2, R, truth, gross = _two_view_scene(rng)
    inl = two_point_ransac(cam.bearings(uv1), cam.bearings(uv2), R, 457.5, OutlierConfig(threshold_px=1.0), rng)
    assert not inl[gross].any()  # every gross outlier is rejected
    assert inl[truth].mean() > 0.95
    # a pure rotation (no parallax) rejects nothing
    inl = two_point_ransac(cam.bearings(uv1), cam.bearings(cam.rotate_undistorted(uv1, R)), R, 457.5,
                           OutlierConfig(), rng)
    assert inl.all()


def test_five_point_ransac_finds_outliers():
    rng = np.random.default_rng(8)
    cam, uv1, uv2, R, truth, gross = _two_view_scene(rng)
    inl = five_point_ransac(uv1, uv2, cam.K, OutlierConfig(threshold_px=1.0))
    assert not inl[gross].any()
    assert inl[truth].mean() > 0.9


def test_detection_spreads_and_respects_limits(euroc_v1_01_static):
    image = cv2.imread(str(sorted((euroc_v1_01_static / "mav0/cam0/data").glob("*.png"))[0]), cv2.IMREAD_GRAYSCALE)
    cfg = DetectionConfig(max_features=120, grid_cols=6, grid_rows=4, min_distance_px=15.0)
    det = FeatureDetector(cfg, image.shape)
    for detector in ("fast", "shi-tomasi"):
        det = FeatureDetector(DetectionConfig(**{**cfg.__dict__, "detector": detector}), image.shape)
        uv = det.detect(image, np.empty((0, 2)))
        assert 60 <= len(uv) <= 120
        d = np.linalg.norm(uv[:, None] - uv[None], axis=-1) + np.eye(len(uv)) * 1e9
        assert d.min() >= 15.0
        counts = np.bincount(grid_cell_index(uv, image.shape, 6, 4), minlength=24)
        # quota ceil(120 / 24) = 5 per cell; the budget textureless cells leave goes round-robin
        # to the others, so no cell gets more than twice its quota and most cells get some
        assert counts.max() <= 10
        assert (counts > 0).sum() >= 18 and np.median(counts) <= 5
        # with live tracks, new features avoid them and only fill the budget
        live = uv[: len(uv) - 15]
        more = det.detect(image, live)
        assert 0 < len(more) <= 120 - len(live)
        assert np.linalg.norm(more[:, None] - live[None], axis=-1).min() >= 15.0 - 1.0


def test_scene_motion_of_a_fisheyes_edge_is_measured_in_its_image():
    """A fixed track is one whose image drift stays below a pixel while the rotation moves the scene there
    (fixed_regions): the scene's motion must be in the image's own (distorted) pixels. In undistorted pixels a
    fisheye's corner, 80 deg off the axis, moves tan-fold more, and live tracks there were dropped as fixed."""
    from vio_cli.frontend.config import ImageConfig, TrackingConfig
    from vio_cli.frontend.fixed_regions import FixedRegionFilter
    from vio_cli.frontend.preprocess import Preprocessor

    f, (w, h) = 300.0, (752, 480)  # the fisheye of benchmarks/bench_end_to_end.py (equidistant, no distortion)
    cam = CameraModel(K=np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1]]), distortion_model="equidistant",
                      distortion=np.zeros(4), resolution=(w, h))
    fixed = FixedRegionFilter(cam, TrackingConfig(), Preprocessor((w, h), ImageConfig(downscale=1)), 10.0)
    raw = np.array([[w / 2 + 1, h / 2], [12.0, 10.0]])  # the centre, a corner (83 deg off the axis)
    R = so3.exp(np.array([0.0, np.radians(0.5), 0.0]))
    moved = fixed.scene_motion(cam.undistort(raw), R)

    def project(bearing):  # equidistant: radius f * angle off the axis
        angle = np.arccos(bearing[:, 2] / np.linalg.norm(bearing, axis=1))
        direction = bearing[:, :2] / np.linalg.norm(bearing[:, :2], axis=1, keepdims=True)
        return direction * f * angle[:, None] + [w / 2, h / 2]

    bearings = cam.bearings(cam.undistort(raw))
    expected = np.linalg.norm(project(bearings @ R) - raw, axis=1)  # R_C1C2: a bearing f1 in C1 is R^T f1 in C2
    np.testing.assert_allclose(moved, expected, rtol=1e-6)
    assert 0.3 < moved[1] / moved[0] < 1.5  # about f * 0.5 deg = 2.6 px at both
