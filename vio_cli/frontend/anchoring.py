"""Keyframe anchoring: the back end sees keyframe observations only, so at a keyframe they are refined
against the last keyframe's image (frame-to-frame KLT survives fast motion and blur but drifts, the
keyframe template does not drift) and held to the tighter keyframe-to-keyframe epipolar check."""

from __future__ import annotations

import numpy as np

from vio_cli.frontend.klt import KltTracker
from vio_cli.frontend.live_tracks import LiveTracks

# the refinement: a 7 px window on one level (the frame-to-frame position is a close guess); a refinement
# moving a track more than 2 px is a wrong match and drops it, and a track whose refinement fails keeps its
# frame-to-frame position
ANCHOR_KEYFRAMES = True
ANCHOR_WIN_SIZE, ANCHOR_LEVELS = 7, 1
ANCHOR_MAX_SHIFT_PX = 2.0
ANCHOR_FORWARD_BACKWARD_PX = 1.0  # the refinement's forward-backward check (KltTracker.klt)
ANCHOR_KEEP_UNREFINED = True
# between consecutive keyframes, on the observations the back end gets, the epipolar check is tighter
# than frame to frame (tracking through blur and a rolling shutter is only good to a pixel or two; the
# anchored keyframe observations are sub-pixel)
KEYFRAME_THRESHOLD_PX = 0.7


class KeyframeAnchor:
    """Anchors with `klt`'s KLT and epipolar check (its camera, config and image scale), the check at threshold_px."""

    def __init__(self, klt: KltTracker, threshold_px: float):
        self.klt = klt
        self.threshold_px = threshold_px  # of the keyframe-to-keyframe epipolar check
        self.image: np.ndarray | None = None  # the last keyframe's image: the anchor

    def refine(self, live: LiveTracks, image: np.ndarray) -> np.ndarray:
        """Refine the positions of the tracks seen at the last keyframe against that keyframe's image,
        from their frame-to-frame positions (live.pts, in place). Where the refinement fails (the
        appearance changed too much since the keyframe) the frame-to-frame position stays; where it moves
        the track by more than ANCHOR_MAX_SHIFT_PX (drift or a wrong match) the track is dropped.
        Returns the keep mask."""
        keep = np.ones(len(live), dtype=bool)
        seen = np.flatnonzero(~np.isnan(live.kf_pts[:, 0]))
        if not ANCHOR_KEYFRAMES or self.image is None or len(seen) == 0:
            return keep
        _, ok, p1 = self.klt.klt(self.image, image, live.kf_pts[seen], live.pts[seen], ANCHOR_WIN_SIZE,
                                 ANCHOR_LEVELS, ANCHOR_FORWARD_BACKWARD_PX)
        shift = np.linalg.norm(p1 - live.pts[seen], axis=1) * self.klt.preprocessor.downscale
        good = ok & (shift < ANCHOR_MAX_SHIFT_PX)
        live.pts[seen[good]] = p1[good]
        keep[seen[(ok & ~good) if ANCHOR_KEEP_UNREFINED else ~good]] = False
        return keep

    def observations(self, live: LiveTracks, image: np.ndarray, R_kf_cur: np.ndarray | None) -> np.ndarray:
        """The keep mask of the tracks at a new keyframe `image`: refined (positions and undistorted
        positions in place), then the epipolar check against the last keyframe (R_kf_cur: the gyro's
        rotation since, or None)."""
        klt = self.klt
        keep = self.refine(live, image)
        live.uv[keep] = klt.camera.undistort(klt.preprocessor.to_full(live.pts[keep]))
        idx = np.flatnonzero(keep & ~np.isnan(live.kf_uv[:, 0]))
        inlier = klt.epipolar_inliers(live.kf_uv[idx], live.uv[idx], R_kf_cur, self.threshold_px)
        keep[idx[~inlier]] = False
        return keep

    def keyframe(self, live: LiveTracks, image: np.ndarray) -> None:
        """`image` became a keyframe with the tracks `live`: the next anchor."""
        self.image = image
        live.kf_pts = live.pts.copy()
        live.kf_uv = live.uv.copy()
