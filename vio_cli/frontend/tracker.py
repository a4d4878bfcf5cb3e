"""Gyro-aided KLT feature tracking with keyframe selection (the paper's front end, Sec. VIII-B1).

Per frame: predict every feature from the gyroscope rotation since the previous frame
(infinite homography on undistorted points, re-distorted into the raw image), refine with
pyramidal Lucas-Kanade from that guess against the template image (the last keyframe by
default, so that no drift accumulates between keyframes), drop tracks failing a
forward-backward check, reject outliers with RANSAC (2-point translation-only given the gyro
rotation, or 5-point), decide whether the frame is a keyframe, and detect new features where
tracks are missing (on keyframes, with the keyframe template). Only the keyframes'
observations are output (tracks.csv), with feature ids stable along each track.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Iterable

import cv2
import numpy as np

from vio_cli.data import Frame, FrontendStats, GroundTruth, ImuSamples, Tracks, interpolate_groundtruth
from vio_cli.frontend.config import FrontendConfig
from vio_cli.frontend.detection import FeatureDetector
from vio_cli.frontend.gyro import body_orientations, camera_rotations_between, static_gyro_bias
from vio_cli.frontend.outliers import five_point_ransac, two_point_ransac
from vio_cli.geometry.camera import CameraModel
from vio_cli.io.errors import InputError


@dataclass(frozen=True)
class FrameReport:
    """What happened on one frame (also handed to the on_frame callback, for progress and drawing)."""

    t_ns: int
    tracked: int  # tracks continued from the previous frame
    new: int  # features detected on this frame
    rejected: int  # tracks dropped by the forward-backward check or RANSAC
    is_keyframe: bool
    time_ms: float  # processing time, image decoding excluded
    detect_ms: float
    track_ms: float  # prediction + KLT forward/backward + undistortion
    reject_ms: float
    keyframe_ms: float
    image: np.ndarray  # the processed (sub-sampled, equalised) image
    raw_uv: np.ndarray  # (N,2) live features, raw pixels of the full-resolution image
    feature_id: np.ndarray  # (N,)
    undistorted_uv: np.ndarray  # (N,2)
    is_new: np.ndarray  # (N,) bool


@dataclass(frozen=True)
class TrackingResult:
    tracks: Tracks  # keyframe observations (tracks.csv)
    stats: FrontendStats
    all_frames: Tracks | None = None  # every frame's observations (undistorted), if asked for
    gyro_bias: np.ndarray = field(default_factory=lambda: np.zeros(3))  # the (mean) bias subtracted
    gyro_ms: float = 0.0  # total time spent integrating the gyro (once per sequence, not per frame)

    def track_lengths(self) -> np.ndarray:
        """Number of keyframe observations of each output track."""
        return self.tracks.track_lengths()


class FeatureTracker:
    """Frame-to-frame state of the front end. Feed frames in time order with `process`."""

    def __init__(self, camera: CameraModel, config: FrontendConfig, seed: int = 0):
        self.camera = camera
        self.config = config
        self.downscale = config.image.downscale
        width, height = camera.resolution
        self.shape = (height // self.downscale, width // self.downscale)  # processed image (h, w)
        self.detector = FeatureDetector(config.detection, self.shape, 1.0 / self.downscale)
        self.clahe = (cv2.createCLAHE(clipLimit=config.image.clahe_clip_limit,
                                      tileGridSize=(config.image.clahe_tiles, config.image.clahe_tiles))
                      if config.image.clahe else None)
        self.rng = np.random.default_rng(seed)
        tc = config.tracking
        self._criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, tc.max_iterations, tc.epsilon)
        # KLT template: the previous frame, or the last keyframe (then no drift accumulates between
        # keyframes: every frame is matched against the same image, only the guess comes from the
        # previous frame)
        self.ref_image: np.ndarray | None = None
        self.ref_pts = np.empty((0, 2), np.float32)  # features in ref_image (processed coordinates)
        self.pts = np.empty((0, 2), np.float32)  # processed-image raw coordinates
        self.ids = np.empty(0, np.int64)
        self.uv = np.empty((0, 2))  # undistorted, full resolution
        self.kf_uv = np.empty((0, 2))  # position at the last keyframe (NaN: born after it)
        self.next_id = 0
        self.R_kf_cur = np.eye(3)  # camera rotation from the last keyframe to now (gyro; identity if none)
        self.n_at_keyframe = 0
        self.last_keyframe_t: int | None = None

    # coordinates: the processed image may be sub-sampled; pixel centres map as (u + 0.5) * s - 0.5
    def _to_full(self, p: np.ndarray) -> np.ndarray:
        return (p.astype(np.float64) + 0.5) * self.downscale - 0.5

    def _to_processed(self, uv: np.ndarray) -> np.ndarray:
        return ((uv + 0.5) / self.downscale - 0.5).astype(np.float32)

    def preprocess(self, image: np.ndarray) -> np.ndarray:
        if self.downscale > 1:
            image = cv2.resize(image, (self.shape[1], self.shape[0]), interpolation=cv2.INTER_AREA)
        if self.clahe is not None:
            image = self.clahe.apply(image)
        return image

    def _track(self, image: np.ndarray, R_prev_cur: np.ndarray | None):
        """KLT from the reference image with the gyro guess, and a forward-backward check."""
        tc = self.config.tracking
        n = len(self.pts)
        if n == 0:
            return np.zeros(0, bool), np.zeros(0, bool), self.pts
        p0 = self.ref_pts.reshape(-1, 1, 2)
        if R_prev_cur is not None and tc.use_gyro:
            guess = self._to_processed(self.camera.distort(self.camera.rotate_undistorted(self.uv, R_prev_cur)))
            win, levels = tc.win_size_gyro, tc.max_level_gyro
        else:
            guess = self.pts.copy()  # where the feature was in the previous frame
            win, levels = tc.win_size, tc.max_level
        guess = guess.reshape(-1, 1, 2)
        flags = cv2.OPTFLOW_USE_INITIAL_FLOW
        p1, st, _ = cv2.calcOpticalFlowPyrLK(self.ref_image, image, p0, guess.copy(), winSize=(win, win),
                                             maxLevel=levels, criteria=self._criteria, flags=flags,
                                             minEigThreshold=tc.min_eigen_threshold)
        # backward from where the forward pass landed, undoing the predicted motion, so that a
        # wrong forward match does not get "confirmed" by starting next to the original point
        back_guess = (p1 - (guess - p0)).astype(np.float32)
        p0_back, st_back, _ = cv2.calcOpticalFlowPyrLK(image, self.ref_image, p1, back_guess,
                                                       winSize=(win, win), maxLevel=levels,
                                                       criteria=self._criteria, flags=flags,
                                                       minEigThreshold=tc.min_eigen_threshold)
        p1 = p1.reshape(-1, 2)
        h, w = self.shape
        inside = (p1[:, 0] >= 0) & (p1[:, 1] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] <= h - 1)
        klt_ok = (st.ravel() == 1) & inside
        fb_err = np.linalg.norm((p0_back - p0).reshape(-1, 2), axis=1)
        fb_ok = klt_ok & (st_back.ravel() == 1) & (fb_err < tc.forward_backward_px / self.downscale)
        return klt_ok, fb_ok, p1

    def _reject(self, uv_prev: np.ndarray, uv_cur: np.ndarray, R_prev_cur: np.ndarray | None) -> np.ndarray:
        oc = self.config.outliers
        if oc.method == "none" or len(uv_cur) == 0:
            return np.ones(len(uv_cur), dtype=bool)
        if oc.method == "two-point" and R_prev_cur is not None:
            focal = 0.5 * (self.camera.K[0, 0] + self.camera.K[1, 1])
            return two_point_ransac(self.camera.bearings(uv_prev), self.camera.bearings(uv_cur), R_prev_cur,
                                    focal, oc, self.rng)
        return five_point_ransac(uv_prev, uv_cur, self.camera.K, oc)

    def _is_keyframe(self, t_ns: int) -> bool:
        kc = self.config.keyframes
        if self.last_keyframe_t is None:
            return True
        dt = (t_ns - self.last_keyframe_t) * 1e-9
        if dt < kc.min_time_gap_s:
            return False
        if dt >= kc.max_time_gap_s:
            return True
        seen = ~np.isnan(self.kf_uv[:, 0])
        if self.n_at_keyframe == 0:
            return len(self.uv) > 0  # nothing was tracked at the last keyframe: start over now
        if seen.sum() < kc.min_tracked_fraction * self.n_at_keyframe:
            return True
        if seen.sum() == 0:
            return True
        # parallax: displacement not explained by the rotation (which carries no depth information)
        predicted = self.camera.rotate_undistorted(self.kf_uv[seen], self.R_kf_cur)
        parallax = float(np.median(np.linalg.norm(self.uv[seen] - predicted, axis=1)))
        return parallax >= kc.min_parallax_px

    def process(self, t_ns: int, image: np.ndarray, R_prev_cur: np.ndarray | None) -> FrameReport:
        """One frame; R_prev_cur is the camera rotation from the previous processed frame (or None)."""
        t_start = time.perf_counter()
        image = self.preprocess(image)
        tracked = rejected = 0
        track_ms = reject_ms = 0.0
        if self.ref_image is not None:
            t0 = time.perf_counter()
            klt_ok, fb_ok, p1 = self._track(image, R_prev_cur)
            uv_cur = self.camera.undistort(self._to_full(p1[fb_ok]))
            t1 = time.perf_counter()
            inlier = self._reject(self.uv[fb_ok], uv_cur, R_prev_cur)
            t2 = time.perf_counter()
            keep = np.flatnonzero(fb_ok)[inlier]
            tracked = len(keep)
            rejected = int(klt_ok.sum()) - tracked
            self.pts = p1[keep].astype(np.float32)
            self.ref_pts = self.ref_pts[keep]
            self.ids = self.ids[keep]
            self.uv = uv_cur[inlier]
            self.kf_uv = self.kf_uv[keep]
            if R_prev_cur is not None:
                self.R_kf_cur = self.R_kf_cur @ R_prev_cur
            track_ms, reject_ms = (t1 - t0) * 1e3, (t2 - t1) * 1e3
        t3 = time.perf_counter()
        is_keyframe = self._is_keyframe(t_ns)
        t4 = time.perf_counter()
        n_new = 0
        keyframe_reference = self.config.tracking.reference == "keyframe"
        # with the keyframe as template, features are born on keyframes only (one template image)
        if self.detector.needs_detection(len(self.pts)) and (is_keyframe or not keyframe_reference):
            new_pts = self.detector.detect(image, self.pts)
            n_new = len(new_pts)
            if n_new:
                self.pts = np.vstack([self.pts, new_pts]).astype(np.float32)
                self.ids = np.concatenate([self.ids, np.arange(self.next_id, self.next_id + n_new)])
                self.next_id += n_new
                self.uv = np.vstack([self.uv, self.camera.undistort(self._to_full(new_pts))])
                self.kf_uv = np.vstack([self.kf_uv, np.full((n_new, 2), np.nan)])
        t5 = time.perf_counter()
        if is_keyframe:
            self.kf_uv = self.uv.copy()
            self.n_at_keyframe = len(self.uv)
            self.R_kf_cur = np.eye(3)
            self.last_keyframe_t = t_ns
        if is_keyframe or not keyframe_reference:
            self.ref_image = image
            self.ref_pts = self.pts.copy()
        t_end = time.perf_counter()
        is_new = np.zeros(len(self.ids), dtype=bool)
        if n_new:
            is_new[-n_new:] = True
        return FrameReport(t_ns=t_ns, tracked=tracked, new=n_new, rejected=rejected, is_keyframe=is_keyframe,
                           time_ms=(t_end - t_start) * 1e3, detect_ms=(t5 - t4) * 1e3, track_ms=track_ms,
                           reject_ms=reject_ms, keyframe_ms=(t4 - t3) * 1e3, image=image,
                           raw_uv=self._to_full(self.pts), feature_id=self.ids.copy(),
                           undistorted_uv=self.uv.copy(), is_new=is_new)


def _concat_tracks(t: list[np.ndarray], ids: list[np.ndarray], uv: list[np.ndarray]) -> Tracks:
    if not t:
        return Tracks(np.empty(0, np.int64), np.empty(0, np.int64), np.empty((0, 2)))
    return Tracks(t_ns=np.concatenate(t).astype(np.int64), feature_id=np.concatenate(ids).astype(np.int64),
                  uv=np.vstack(uv))


def keep_long_tracks(tracks: Tracks, min_observations: int) -> Tracks:
    """The rows of tracks observed at least min_observations times."""
    ids, counts = np.unique(tracks.feature_id, return_counts=True)
    keep = np.isin(tracks.feature_id, ids[counts >= min_observations])
    return tracks.select(keep)


def track_sequence(frames: Iterable[Frame], camera: CameraModel, config: FrontendConfig,
                   R_BC: np.ndarray | None = None, imu: ImuSamples | None = None,
                   frame_times_ns: np.ndarray | None = None, record_all_frames: bool = False,
                   on_frame: Callable[[FrameReport], None] | None = None) -> TrackingResult:
    """Track features through `frames` (time order); keyframe observations in, tracks.csv rows out.

    R_BC is cam0's rotation in the body (IMU) frame (T_BS[:3, :3]); with `imu` given (gyro bias
    already removed, see debias_gyro) and config.tracking.use_gyro, each frame's features are
    predicted from the gyro rotation. frame_times_ns (all frames that may come) lets the gyro be
    integrated once for the whole sequence instead of per frame pair.
    """
    cv2.setNumThreads(config.opencv_threads)
    tracker = FeatureTracker(camera, config)
    use_imu = imu is not None and R_BC is not None and len(imu) >= 2
    t0 = time.perf_counter()
    orientation_at: dict[int, np.ndarray] = {}
    if use_imu and frame_times_ns is not None:
        orientation_at = dict(zip(np.asarray(frame_times_ns).tolist(), body_orientations(imu, frame_times_ns)))
    gyro_ms = (time.perf_counter() - t0) * 1e3
    kf_t, kf_ids, kf_uv, all_t, all_ids, all_uv = [], [], [], [], [], []
    rows: list[tuple] = []
    prev_t: int | None = None
    for frame in frames:
        R_prev_cur = None
        if use_imu and prev_t is not None:
            t0 = time.perf_counter()
            if prev_t in orientation_at and frame.t_ns in orientation_at:
                R_WB = np.stack([orientation_at[prev_t], orientation_at[frame.t_ns]])
            else:
                R_WB = body_orientations(imu, np.array([prev_t, frame.t_ns]))
            if np.all(np.isfinite(R_WB)):
                R_prev_cur = camera_rotations_between(R_WB, R_BC)[0]
            gyro_ms += (time.perf_counter() - t0) * 1e3
        report = tracker.process(frame.t_ns, frame.image, R_prev_cur)
        prev_t = frame.t_ns
        rows.append((report.t_ns, report.tracked, report.new, report.rejected, report.is_keyframe, report.time_ms,
                     report.detect_ms, report.track_ms, report.reject_ms, report.keyframe_ms, frame.decode_ms))
        if report.is_keyframe and len(report.feature_id):
            kf_t.append(np.full(len(report.feature_id), report.t_ns))
            kf_ids.append(report.feature_id)
            kf_uv.append(report.undistorted_uv)
        if record_all_frames and len(report.feature_id):
            all_t.append(np.full(len(report.feature_id), report.t_ns))
            all_ids.append(report.feature_id)
            all_uv.append(report.undistorted_uv)
        if on_frame is not None:
            on_frame(report)
    if not rows:
        raise InputError(None, "no frames to track")
    cols = list(zip(*rows))
    stats = FrontendStats(t_ns=np.array(cols[0], np.int64), tracked=np.array(cols[1], np.int64),
                          new=np.array(cols[2], np.int64), rejected=np.array(cols[3], np.int64),
                          is_keyframe=np.array(cols[4], bool), time_ms=np.array(cols[5]),
                          detect_ms=np.array(cols[6]), track_ms=np.array(cols[7]), reject_ms=np.array(cols[8]),
                          keyframe_ms=np.array(cols[9]), decode_ms=np.array(cols[10]))
    tracks = keep_long_tracks(_concat_tracks(kf_t, kf_ids, kf_uv), config.keyframes.min_track_keyframes)
    all_frames = _concat_tracks(all_t, all_ids, all_uv) if record_all_frames else None
    return TrackingResult(tracks=tracks, stats=stats, all_frames=all_frames, gyro_ms=gyro_ms)


def debias_gyro(imu: ImuSamples, config: FrontendConfig, groundtruth: GroundTruth | None = None,
                warn: Callable[[str], None] | None = None) -> tuple[ImuSamples, np.ndarray]:
    """imu with the gyro bias removed, per config.tracking.gyro_bias_source, and the (mean) bias removed.

    gyro_bias_source groundtruth needs `groundtruth` (its bias at each sample, held at the first and
    last value outside its span)."""
    tc = config.tracking
    if tc.gyro_bias_source == "groundtruth":
        if groundtruth is None:
            raise ValueError("gyro_bias_source groundtruth needs the ground truth")
        at = interpolate_groundtruth(groundtruth, np.clip(imu.t_ns, groundtruth.t_ns[0], groundtruth.t_ns[-1]))
        return ImuSamples(imu.t_ns, imu.gyro - at.bg, imu.acc), at.bg.mean(axis=0)
    bias = static_gyro_bias(imu) if tc.gyro_bias_source == "static-start" else None
    if bias is None:
        if tc.gyro_bias_source == "static-start" and warn is not None:
            warn("imu0 does not start still; the gyro prediction uses tracking.gyro_bias")
        bias = np.asarray(tc.gyro_bias, dtype=float)
    return ImuSamples(imu.t_ns, imu.gyro - bias, imu.acc), bias
