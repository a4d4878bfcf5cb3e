"""Following tracks from one image into the next: pyramidal Lucas-Kanade from the predicted positions
(MotionPrediction) with a forward-backward check, then the frame-to-frame epipolar check; and the
tracks a frame lost (blur, a fast turn) re-tried on the next frames from the image they were last seen
in, so that a blurred frame loses tracks but does not end them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from vio_cli.frontend.config import TrackingConfig
from vio_cli.frontend.live_tracks import LiveTracks
from vio_cli.frontend.prediction import GyroCheck, MotionPrediction
from vio_cli.frontend.preprocess import Preprocessor
from vio_cli.geometry.camera import CameraModel

# (undistorted pixels in view 1, in view 2, the rotation R_C1C2 between them or None, threshold px) -> inlier mask
EpipolarInliers = Callable[[np.ndarray, np.ndarray, "np.ndarray | None", float], np.ndarray]

# Pyramidal KLT frame to frame. Without a rotation prediction (the first frame pairs, no IMU, use_gyro
# false) a 21 px window over 3 levels follows the 20-60 px per frame of handheld turns; with one, only
# the translation-induced motion is left, and a small window is also more accurate: a translation-only
# KLT window is biased by the patch's perspective deformation in proportion to its size
# (tests/frontend/test_frontend_sim.py measures the error against the rendered ground truth)
KLT_WIN_SIZE, KLT_LEVELS = 21, 3
KLT_WIN_SIZE_GYRO, KLT_LEVELS_GYRO = 7, 3
KLT_MAX_ITERATIONS, KLT_EPSILON = 20, 0.03  # the iteration's stop: OpenCV's criteria
KLT_MIN_EIGEN_THRESHOLD = 1e-4  # OpenCV's minEigThreshold: a flat patch has no position to find
# a frame losing at least this many and this fraction of its tracks in view at once (blur) keeps them for
# a re-try on the next tracking.max_lost_frames frames: each re-try costs a KLT call per group
MIN_LOST_TO_RETRY, MIN_LOST_FRACTION_TO_RETRY = 5, 0.1
# the forward-backward check frame to frame (tracking.forward_backward): a track tracked back to the previous
# frame must land within this (full-resolution px) of where it started, else the forward match was a wrong one
FORWARD_BACKWARD_PX = 1.0


def _inside(p: np.ndarray, w: int, h: int) -> np.ndarray:
    return (p[:, 0] >= 0) & (p[:, 1] >= 0) & (p[:, 0] <= w - 1) & (p[:, 1] <= h - 1)


@dataclass
class LostTracks:
    """Tracks that KLT lost on one frame, re-tried on the next frames from the image they were last seen in."""

    tracks: LiveTracks
    image: np.ndarray  # the processed image they were last seen in
    t_ns: int  # its time
    R_then_cur: np.ndarray  # gyro rotation from then to the current frame (identity without a gyro)
    have_gyro: bool
    frames_lost: int = 0


class KltTracker:
    """KLT frame to frame (config: tracking.*) and the lost tracks kept for re-trying."""

    def __init__(self, camera: CameraModel, config: TrackingConfig, preprocessor: Preprocessor,
                 prediction: MotionPrediction, epipolar_inliers: EpipolarInliers, threshold_px: float,
                 gyro_check: GyroCheck):
        self.camera = camera
        self.config = config
        self.preprocessor = preprocessor
        self.prediction = prediction
        self.epipolar_inliers = epipolar_inliers
        self.threshold_px = threshold_px  # of the frame-to-frame epipolar check
        self._criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, KLT_MAX_ITERATIONS, KLT_EPSILON)
        self.lost: list[LostTracks] = []
        self.gyro_check = gyro_check  # whether the images confirmed the gyro's rotation (forward_backward)

    def klt(self, template: np.ndarray, image: np.ndarray, p0: np.ndarray, guess: np.ndarray, win: int,
            levels: int, forward_backward_px: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pyramidal KLT of p0 (template) into image from `guess`, with a forward-backward check: tracked
        back into `template`, a match must land within forward_backward_px (full-resolution px; 0: no check)
        of where it started, else it was a wrong one. (found, passed the check, positions)."""
        if len(p0) == 0:
            return np.zeros(0, bool), np.zeros(0, bool), np.empty((0, 2), np.float32)
        flags = cv2.OPTFLOW_USE_INITIAL_FLOW
        p0 = p0.reshape(-1, 1, 2).astype(np.float32)
        guess = guess.reshape(-1, 1, 2).astype(np.float32)
        p1, st, _ = cv2.calcOpticalFlowPyrLK(template, image, p0, guess.copy(), winSize=(win, win),
                                             maxLevel=levels, criteria=self._criteria, flags=flags,
                                             minEigThreshold=KLT_MIN_EIGEN_THRESHOLD)
        h, w = self.preprocessor.shape
        found = (st.ravel() == 1) & _inside(p1.reshape(-1, 2), w, h)
        if forward_backward_px <= 0:
            return found, found, p1.reshape(-1, 2)
        # backward from where the forward pass landed, undoing the predicted motion, so that a
        # wrong forward match does not get "confirmed" by starting next to the original point
        back_guess = (p1 - (guess - p0)).astype(np.float32)
        p0_back, st_back, _ = cv2.calcOpticalFlowPyrLK(image, template, p1, back_guess,
                                                       winSize=(win, win), maxLevel=levels,
                                                       criteria=self._criteria, flags=flags,
                                                       minEigThreshold=KLT_MIN_EIGEN_THRESHOLD)
        fb_err = np.linalg.norm((p0_back - p0).reshape(-1, 2), axis=1)
        ok = found & (st_back.ravel() == 1) & (fb_err < forward_backward_px / self.preprocessor.downscale)
        return found, ok, p1.reshape(-1, 2)

    def follow(self, tracks: LiveTracks, template: np.ndarray, image: np.ndarray, R: np.ndarray | None,
               dt_s: float) -> tuple[LiveTracks, LiveTracks, int, np.ndarray]:
        """KLT `tracks` from `template` into `image` (R: gyro rotation between them, or None), then the
        frame-to-frame epipolar check. Returns (followed, lost by KLT, rejected by RANSAC, the followed
        tracks' undistorted positions in `template`)."""
        guess, gyro = self.prediction.predict(tracks, template, image, R, dt_s)
        win, levels = (KLT_WIN_SIZE_GYRO, KLT_LEVELS_GYRO) if gyro else (KLT_WIN_SIZE, KLT_LEVELS)
        mode = self.config.forward_backward
        check = mode == "always" or (mode == "unless-gyro-confirmed" and not (gyro and self.gyro_check.confirmed))
        _, ok, p1 = self.klt(template, image, tracks.pts, guess, win, levels, FORWARD_BACKWARD_PX if check else 0.0)
        uv_cur = self.camera.undistort(self.preprocessor.to_full(p1[ok]))
        inlier = self.epipolar_inliers(tracks.uv[ok], uv_cur, R, self.threshold_px)
        keep = np.flatnonzero(ok)[inlier]
        followed = tracks.select(keep)
        before = followed.uv.copy()
        followed.vel = (p1[keep] - followed.pts) / dt_s
        followed.pts = p1[keep].astype(np.float32)
        followed.uv = uv_cur[inlier]
        # lost: KLT failed although the track should still be in view (blur, not leaving the image)
        h, w = self.preprocessor.shape
        m = KLT_WIN_SIZE // 2
        in_view = (guess[:, 0] >= m) & (guess[:, 1] >= m) & (guess[:, 0] <= w - 1 - m) & (guess[:, 1] <= h - 1 - m)
        return followed, tracks.select(~ok & in_view), int((~inlier).sum()), before

    def retry_lost(self, image: np.ndarray, t_ns: int, R_prev_cur: np.ndarray | None) -> tuple[list[LiveTracks], int]:
        """Re-try the lost tracks, each group from the image it was last seen in, into `image` (at t_ns;
        R_prev_cur: the gyro's rotation since the previous frame, or None). Returns the tracks found again,
        one array per group in order, and how many the epipolar check rejected. A group is given up
        after tracking.max_lost_frames frames."""
        tc = self.config
        found_groups, rejected, still_lost = [], 0, []
        for group in self.lost:
            if R_prev_cur is not None:
                group.R_then_cur = group.R_then_cur @ R_prev_cur
            else:
                group.have_gyro = False
            found, gone, bad, _ = self.follow(group.tracks, group.image, image,
                                              group.R_then_cur if group.have_gyro else None,
                                              max((t_ns - group.t_ns) * 1e-9, 1e-6))
            found_groups.append(found)
            rejected += bad
            group.frames_lost += 1
            if len(gone) and group.frames_lost < tc.max_lost_frames:
                group.tracks = gone
                still_lost.append(group)
        self.lost = still_lost
        return found_groups, rejected

    def keep_lost(self, lost: LiveTracks, n_before: int, image: np.ndarray, t_ns: int,
                  R_prev_cur: np.ndarray | None) -> None:
        """Keep the tracks `follow` lost from `image` (the previous frame, at t_ns, where n_before tracks were
        live) for re-trying: re-trying costs a KLT call per group, worth it when a frame loses many tracks at
        once (blur)."""
        tc = self.config
        if tc.max_lost_frames > 0 and len(lost) >= max(MIN_LOST_TO_RETRY, MIN_LOST_FRACTION_TO_RETRY * n_before):
            self.lost.append(LostTracks(lost, image, t_ns, np.eye(3), R_prev_cur is not None or not tc.use_gyro))

    def lost_positions(self) -> np.ndarray:
        """Where the lost tracks were last seen (detection leaves room for them to come back)."""
        if not self.lost:
            return np.empty((0, 2), np.float32)
        return np.vstack([g.tracks.pts for g in self.lost]).astype(np.float32)

    def keyframe(self) -> None:
        """A keyframe: the lost tracks were not seen at it."""
        for group in self.lost:
            group.tracks.kf_pts[:] = np.nan
            group.tracks.kf_uv[:] = np.nan
