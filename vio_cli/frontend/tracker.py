"""Feature tracking with keyframe selection (the paper's front end, Sec. VIII-B1), built for real
imagery: phones, blur, overlays, repeated frames, fast handheld turns.

Per frame: skip it if it repeats the previous image bit for bit (preprocess); predict every feature
(prediction: from the gyroscope rotation since the previous frame, or without a gyro from the image's
global shift); refine with pyramidal Lucas-Kanade frame to frame and drop tracks failing a
forward-backward check or RANSAC (klt, outliers: 2-point translation-only given the gyro rotation, or
5-point); keep the tracks a blurred frame lost for a re-try on the next frames (klt); drop tracks fixed in
the image (fixed_regions: overlays, vehicle body); decide whether the frame is a keyframe (keyframes:
rotation-compensated parallax in degrees, surviving fraction, and time: every keyframes.max_time_gap_s
while moving, fewer while still, for the back end's IMU intervals); at a keyframe refine the
observations against the last keyframe's image (anchoring: no drift accumulates in what the back end
sees) and hold them to a keyframe-to-keyframe epipolar check; detect new features where tracks are
missing (not on blurred frames). Only the keyframes' observations are output (tracks.csv), with feature
ids stable along each track. Images wider than image.max_width_px are tracked sub-sampled, with
coordinates returned at full resolution.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Iterable

import cv2
import numpy as np

from vio_cli.data import Frame, FrontendStats, ImuSamples, Tracks
from vio_cli.frontend.anchoring import KEYFRAME_THRESHOLD_PX, KeyframeAnchor
from vio_cli.frontend.config import FrontendConfig
from vio_cli.frontend.detection import FeatureDetector
from vio_cli.frontend.fixed_regions import FixedRegionFilter
from vio_cli.frontend.frame_stats import FrameStats, PhaseClock, frontend_stats
from vio_cli.frontend.gyro import FrameRotations
from vio_cli.frontend.keyframe_rows import KeyframeRows
from vio_cli.frontend.keyframes import KeyframePolicy
from vio_cli.frontend.klt import KltTracker
from vio_cli.frontend.live_tracks import LiveTracks
from vio_cli.frontend.outliers import MIN_RANSAC_POINTS, EpipolarCheck
from vio_cli.frontend.prediction import GyroCheck, MotionPrediction
from vio_cli.frontend.preprocess import BlurTest, Preprocessor, RepeatedFrames
from vio_cli.geometry.camera import CameraModel
from vio_cli.geometry.kabsch import kabsch
from vio_cli.io.errors import InputError

# features are detected on keyframes, and between keyframes only when fewer than this fraction of
# detection.max_features are alive (a fast turn emptied the image): a feature born between keyframes
# drifts frame to frame until the next keyframe anchors it
DETECT_BETWEEN_KEYFRAMES_BELOW = 0.5
# no detection on a blurred frame (preprocess.BlurTest) unless fewer than this many features are alive
MIN_FEATURES_WHEN_BLURRED = 20
MIN_TRACK_KEYFRAMES = 2  # tracks.csv keeps tracks seen at this many keyframes: one view constrains nothing


@dataclass(frozen=True)
class FrameReport:
    """What happened on one frame (also handed to the on_frame callback, for progress and drawing)."""

    stats: FrameStats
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
    gyro_rejected: str | None = None  # why the gyro stopped being used (it disagreed with the images)

    def track_lengths(self) -> np.ndarray:
        """Number of keyframe observations of each output track."""
        return self.tracks.track_lengths()


class FeatureTracker:
    """Frame-to-frame state of the front end. Feed frames in time order with `process`."""

    def __init__(self, camera: CameraModel, config: FrontendConfig, seed: int = 0):
        self.camera = camera
        self.config = config
        tc = config.tracking
        self.preprocessor = Preprocessor(camera.resolution, config.image)
        self.repeats = RepeatedFrames(config)
        self.blur = BlurTest(config.detection)
        self.detector = FeatureDetector(config.detection, self.preprocessor.shape, 1.0 / self.preprocessor.downscale)
        self.epipolar = EpipolarCheck(camera, config.outliers, np.random.default_rng(seed))
        self.gyro_check = GyroCheck(camera, tc)
        self.klt = KltTracker(camera, tc, self.preprocessor, MotionPrediction(camera, tc, self.preprocessor),
                              self._epipolar_inliers, config.outliers.threshold_px, self.gyro_check)
        self.anchor = KeyframeAnchor(self.klt, KEYFRAME_THRESHOLD_PX)
        self.keyframes = KeyframePolicy(camera, config.keyframes)
        self.fixed = FixedRegionFilter(camera, tc, self.preprocessor, self.detector.min_distance)
        self.prev_image: np.ndarray | None = None  # the last processed frame (KLT template frame to frame)
        self.prev_t: int | None = None
        self.live = LiveTracks.empty()
        self.next_id = 0
        self._clock = PhaseClock()  # of the frame being processed

    def pending_ids(self) -> np.ndarray:
        """The ids of the tracks that may be observed again: alive, or lost and kept for a re-try."""
        return np.concatenate([self.live.ids, *(group.tracks.ids for group in self.klt.lost)])

    def _epipolar_inliers(self, uv_prev: np.ndarray, uv_cur: np.ndarray, R_prev_cur: np.ndarray | None,
                          threshold_px: float) -> np.ndarray:
        """The epipolar check between two views (outliers.EpipolarCheck), timed as the frame's reject phase."""
        with self._clock.phase("reject"):
            return self.epipolar.inliers(uv_prev, uv_cur, R_prev_cur, threshold_px)

    def _frame_rotation(self, uv_prev: np.ndarray, uv_cur: np.ndarray, R_prev_cur: np.ndarray | None
                        ) -> np.ndarray | None:
        """The camera's rotation between the frames: the gyro's, else the best fit to the tracks
        (Kabsch on their bearings; the few fixed ones do not move it), None with too few tracks."""
        if R_prev_cur is not None:
            return R_prev_cur
        if len(uv_cur) < MIN_RANSAC_POINTS:
            return None
        return kabsch(self.camera.bearings(uv_cur), self.camera.bearings(uv_prev))

    def _track_frame(self, t_ns: int, image: np.ndarray, R_prev_cur: np.ndarray | None) -> tuple[int, int]:
        """Follow the live tracks (and re-try the lost ones) into `image`: (tracked, rejected)."""
        dt_s = max((t_ns - self.prev_t) * 1e-9, 1e-6)
        n_before = len(self.live)
        followed, lost, rejected, before = self.klt.follow(self.live, self.prev_image, image, R_prev_cur, dt_s)
        if R_prev_cur is not None:
            self.gyro_check.add(before, followed.uv, R_prev_cur)
        R_frame = self._frame_rotation(before, followed.uv, R_prev_cur)
        scene_motion = self.fixed.scene_motion(before, R_frame)
        recovered, bad = self.klt.retry_lost(image, t_ns, R_prev_cur)
        for found in recovered:
            followed = followed.concat(found)
            # how far the rotation moved a re-found track's scene point is not known: the others' median
            fill = np.median(scene_motion) if len(scene_motion) else 0.0
            scene_motion = np.concatenate([scene_motion, np.full(len(found), fill)])
        self.klt.keep_lost(lost, n_before, self.prev_image, self.prev_t, R_prev_cur)
        self.live, dropped = self.fixed.drop(followed, scene_motion, image, R_frame)
        self.keyframes.add_rotation(R_prev_cur)
        return len(self.live), rejected + bad + dropped

    def _detect(self, image: np.ndarray, is_keyframe: bool) -> int:
        """New features where tracks are missing, at a keyframe or when few are left (not on a blurred
        frame unless very few are left): how many."""
        dc = self.config.detection
        blurred = self.blur.is_blurred(image)  # (every frame: the sharpness of the recent ones)
        between = len(self.live) < DETECT_BETWEEN_KEYFRAMES_BELOW * dc.max_features
        if not (self.detector.needs_detection(len(self.live)) and (is_keyframe or between)
                and (not blurred or len(self.live) < MIN_FEATURES_WHEN_BLURRED)):
            return 0
        occupied = np.vstack([self.live.pts, self.klt.lost_positions()])
        new_pts = self.detector.detect(image, occupied, self.fixed.regions.allowed)
        n_new = len(new_pts)
        if n_new:
            ids = np.arange(self.next_id, self.next_id + n_new)
            self.next_id += n_new
            born = LiveTracks.born(new_pts, ids, self.camera.undistort(self.preprocessor.to_full(new_pts)))
            self.live = self.live.concat(born)
        return n_new

    def process(self, t_ns: int, image: np.ndarray, R_prev_cur: np.ndarray | None,
                imu_turn_deg: float | None = None) -> FrameReport:
        """One frame; R_prev_cur is the camera rotation from the previous processed frame (or None);
        imu_turn_deg the IMU's rotation angle since then (whatever the camera-IMU rotation, with the gyro
        in use or not; None: no IMU), for the keyframe policy (KeyframePolicy._imu_detached)."""
        self._clock = clock = PhaseClock()
        if self.repeats.is_repeat(t_ns, image):
            empty = np.empty((0, 2))
            return FrameReport(FrameStats(t_ns, 0, 0, 0, False, clock.times(), repeated=True), image=self.prev_image,
                               raw_uv=empty, feature_id=np.empty(0, np.int64), undistorted_uv=empty,
                               is_new=np.zeros(0, bool))
        raw = image
        if self.gyro_check.rejected is not None:
            R_prev_cur = None
        image = self.preprocessor(image)
        tracked = rejected = 0
        if self.prev_image is not None:
            with clock.phase("track"):
                tracked, rejected = self._track_frame(t_ns, image, R_prev_cur)
        with clock.phase("keyframe"):
            self.keyframes.add_imu_turn(imu_turn_deg)
            is_keyframe = self.keyframes.is_keyframe(t_ns, self.live)
            if is_keyframe and self.anchor.image is not None:
                keep = self.anchor.observations(self.live, image, self.keyframes.gyro_rotation())
                rejected += int((~keep).sum())
                tracked -= int((~keep).sum())
                self.live = self.live.select(keep)
        with clock.phase("detect"):
            n_new = self._detect(image, is_keyframe)
        live = self.live
        if is_keyframe:
            self.anchor.keyframe(live, image)
            self.klt.keyframe()
            self.keyframes.keyframe(t_ns, len(live))
        self.prev_image, self.prev_t = image, t_ns
        self.repeats.processed(raw)
        times = clock.times()
        is_new = np.zeros(len(live), dtype=bool)
        if n_new:
            is_new[-n_new:] = True
        return FrameReport(FrameStats(t_ns, tracked, n_new, rejected, is_keyframe, times), image=image,
                           raw_uv=self.preprocessor.to_full(live.pts), feature_id=live.ids.copy(),
                           undistorted_uv=live.uv.copy(), is_new=is_new)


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
                   on_frame: Callable[[FrameReport], None] | None = None,
                   warn: Callable[[str], None] | None = None,
                   on_keyframe: Callable[[int, np.ndarray, np.ndarray], None] | None = None) -> TrackingResult:
    """Track features through `frames` (time order); keyframe observations in, tracks.csv rows out.

    R_BC is cam0's rotation in the body (IMU) frame (T_BS[:3, :3]); with `imu` given (gyro bias
    already removed, see gyro.debias_gyro) and config.tracking.use_gyro, each frame's features are
    predicted from the gyro rotation, and outlier rejection and parallax use it (with use_gyro
    false the gyro is not used at all: the camera-IMU rotation may be unknown, see vio calibrate).
    frame_times_ns (all frames that may come) lets the gyro be integrated once for the whole
    sequence instead of per frame pair. on_keyframe(t_ns, feature ids, uv) is called with the rows of each
    keyframe of tracks.csv as soon as they are final (keyframe_rows.KeyframeRows), in time order; the
    tracks found fixed in the image at the end of the sequence may remove some (the returned tracks have
    the last word).
    """
    cv2.setNumThreads(config.opencv_threads)
    tracker = FeatureTracker(camera, config)
    rotations = FrameRotations(imu, R_BC, config.tracking.use_gyro, frame_times_ns)
    kf_t, kf_ids, kf_uv, all_t, all_ids, all_uv = [], [], [], [], [], []
    frame_stats: list[FrameStats] = []
    decode_ms: list[float] = []
    prev_t: int | None = None
    rows = KeyframeRows(MIN_TRACK_KEYFRAMES) if on_keyframe is not None else None
    for frame in frames:
        R_prev_cur, turn = rotations.between(prev_t, frame.t_ns)
        report = tracker.process(frame.t_ns, frame.image, R_prev_cur, turn)
        frame_stats.append(report.stats)
        decode_ms.append(frame.decode_ms)
        if not report.stats.repeated:  # a skipped frame: the next rotation is from the last processed one
            prev_t = frame.t_ns
        if tracker.gyro_check.rejected is not None and rotations.use_gyro:
            rotations.use_gyro = False
            if warn is not None:
                warn(f"at t = {frame.t_ns} ns, {tracker.gyro_check.rejected}")
        n = len(report.feature_id)
        if report.stats.is_keyframe and n:
            kf_t.append(np.full(n, frame.t_ns))
            kf_ids.append(report.feature_id)
            kf_uv.append(report.undistorted_uv)
            if rows is not None:
                for released in rows.keyframe(frame.t_ns, report.feature_id, report.undistorted_uv,
                                               tracker.pending_ids()):
                    on_keyframe(*released)
        if record_all_frames and n:
            all_t.append(np.full(n, frame.t_ns))
            all_ids.append(report.feature_id)
            all_uv.append(report.undistorted_uv)
        if on_frame is not None:
            on_frame(report)
    if not frame_stats:
        raise InputError(None, "no frames to track")
    if rows is not None:
        for released in rows.finish():
            on_keyframe(*released)
    tracks = tracker.fixed.select_output(_concat_tracks(kf_t, kf_ids, kf_uv))
    tracks = keep_long_tracks(tracks, MIN_TRACK_KEYFRAMES)
    all_frames = _concat_tracks(all_t, all_ids, all_uv) if record_all_frames else None
    return TrackingResult(tracks=tracks, stats=frontend_stats(frame_stats, decode_ms), all_frames=all_frames,
                          gyro_ms=rotations.ms, gyro_rejected=tracker.gyro_check.rejected)
