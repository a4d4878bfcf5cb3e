"""Image regions fixed in the image, that do not move with the scene: text overlays burnt into the video (a
phone app's banner, a timestamp), the vehicle's own body or a lens mount in view. (Fixed in the image, whatever
the camera does; "still" is the platform at rest.) The config key is tracking.static_scene_motion_px.

Features there follow the camera, not the world, and would poison the back end; KLT on scene points
passing under an overlay is corrupted by it too. Two kinds of evidence mark such a region, both only
where the camera's rotation moves the scene in the image (the gyro's, or the best fit to the tracks):
a translating camera leaves the scene near its focus of expansion put in the image too, for as long as a
platform flies straight, and that is no overlay:
- pixels: a textured pixel (an L1 grey-level gradient of at least MIN_GRADIENT) whose grey level
  stays the same over `frames` consecutive frames whose rotation moves the scene there by more than
  `min_motion_px` (frames that do not are skipped; on a copy sub-sampled to about
  EVIDENCE_WIDTH pixels, which averages sensor noise away and keeps strokes of text a pixel or more
  wide). Texture is required because a uniform wall stays the same too, without being in front of
  the camera;
- tracks: a track that stays put while the rotation moves the scene there (FixedRegionFilter.drop_fixed_tracks)
  blocks a disc around itself.
The union, grown by `margin_px` (a KLT window must not overlap it), each connected region filled to
its bounding box, is where nothing is detected and where tracks end.
"""

from __future__ import annotations

import cv2
import numpy as np

from vio_cli.data import Tracks
from vio_cli.frontend.config import TrackingConfig
from vio_cli.frontend.live_tracks import LiveTracks
from vio_cli.frontend.preprocess import Preprocessor
from vio_cli.geometry.camera import CameraModel

EVIDENCE_WIDTH = 480  # the pixel evidence is gathered sub-sampled to about this width (at least 1:1)
MIN_GRADIENT = 12.0  # grey levels per (sub-sampled) pixel: text, edges, corners; not a plain wall
FLOW_GRID = (8, 12)  # rows, cols of the rotation's image motion for the pixel evidence
# a track that never moved more than FIXED_MAX_MOTION_PX from its birth while the camera's rotation moved
# the scene there by more than tracking.static_scene_motion_px is fixed in the image: above KLT's jitter,
# far below any scene motion
FIXED_MAX_MOTION_PX = 1.5
# ... and so are pixels changing by at most FIXED_MAX_CHANGE grey levels (sensor noise) over FIXED_FRAMES
# consecutive frames in which the rotation moved the scene there by more than FIXED_MIN_MOTION_PX; both
# regions, grown by FIXED_MARGIN_PX (full-resolution px), hold no feature
FIXED_MAX_CHANGE, FIXED_FRAMES, FIXED_MIN_MOTION_PX, FIXED_MARGIN_PX = 3.0, 8, 3.0, 10.0


class FixedRegions:
    """The evidence and the regions found fixed in the (processed) image."""

    def __init__(self, shape: tuple[int, int], max_change: float, frames: int, margin_px: float,
                 min_motion_px: float = 3.0):
        h, w = shape
        self.shape = shape
        self.scale = max(w // EVIDENCE_WIDTH, 1)
        self.small_shape = (max(h // self.scale, 1), max(w // self.scale, 1))
        self.max_change = int(round(max_change))
        self.frames = min(int(frames), 250)
        self.margin = max(int(round(margin_px)), 0)
        self.min_motion_px = float(min_motion_px)
        self.unchanged = np.zeros(self.small_shape, np.uint8)  # consecutive moving frames without change (<= 255)
        self.n_fixed = 0  # pixels of self.unchanged at or above self.frames
        self.points = np.zeros(shape, np.uint8)  # 255 in discs around fixed tracks
        self.previous: np.ndarray | None = None
        self.blocked = np.zeros(shape, bool)  # True: fixed (no detection, tracks end)
        self.allowed = np.full(shape, 255, np.uint8)  # detection mask: 0 where blocked

    def _small(self, image: np.ndarray) -> np.ndarray:
        if self.scale == 1:
            return image
        return cv2.resize(image, (self.small_shape[1], self.small_shape[0]), interpolation=cv2.INTER_AREA)

    def update(self, image: np.ndarray, rotation_flow: np.ndarray | None) -> None:
        """Add the evidence of a new (processed) frame; `rotation_flow`: how far the camera's rotation
        since the previous frame moved the scene, processed px on a coarse grid over the image (None:
        unknown; the frame adds no evidence). (8-bit OpenCV operations throughout: this runs on every
        frame.)"""
        small = self._small(image)
        moving = None
        if rotation_flow is not None and float(rotation_flow.max()) > self.min_motion_px:
            flow = cv2.resize(rotation_flow, (self.small_shape[1], self.small_shape[0]), interpolation=cv2.INTER_LINEAR)
            moving = cv2.compare(flow, self.min_motion_px, cv2.CMP_GT)
        if self.previous is not None and moving is not None:
            same = cv2.compare(cv2.absdiff(small, self.previous), self.max_change, cv2.CMP_LE)
            # L1 gradient (Sobel / 8 per axis) at least MIN_GRADIENT: textured
            gx = cv2.convertScaleAbs(cv2.Sobel(small, cv2.CV_16S, 1, 0, ksize=3), alpha=1 / 8)
            gy = cv2.convertScaleAbs(cv2.Sobel(small, cv2.CV_16S, 0, 1, ksize=3), alpha=1 / 8)
            textured = cv2.compare(cv2.add(gx, gy), MIN_GRADIENT, cv2.CMP_GE)
            counted = cv2.bitwise_and(cv2.add(self.unchanged, 1), cv2.bitwise_and(same, textured))
            # where the rotation did not move the scene the count stays as it was
            self.unchanged = cv2.bitwise_or(cv2.bitwise_and(counted, moving),
                                            cv2.bitwise_and(self.unchanged, cv2.bitwise_not(moving)))
            n_fixed = cv2.countNonZero(cv2.compare(self.unchanged, self.frames, cv2.CMP_GE))
            if n_fixed != self.n_fixed:
                self.n_fixed = n_fixed
                self._rebuild()
        self.previous = small

    def block_points(self, pts: np.ndarray, radius: float) -> None:
        """Fixed tracks at pts (N,2), processed-image coordinates."""
        r = max(int(round(radius)), 1)
        for u, v in pts:
            cv2.circle(self.points, (int(round(u)), int(round(v))), r, 255, thickness=-1)
        if len(pts):
            self._rebuild()

    def _rebuild(self) -> None:
        h, w = self.shape
        pixels = cv2.compare(self.unchanged, self.frames, cv2.CMP_GE)
        if self.scale > 1:
            pixels = cv2.resize(pixels, (w, h), interpolation=cv2.INTER_NEAREST)
        blocked = cv2.max(pixels, self.points)
        if self.margin > 0:
            k = 2 * self.margin + 1
            blocked = cv2.dilate(blocked, np.ones((k, k), np.uint8))
        # a region is blocked whole (its bounding box): the evidence finds a text's strokes, not the
        # gaps between its letters, where a scene point under the text is corrupted by it all the same
        n, _, boxes, _ = cv2.connectedComponentsWithStats(blocked, connectivity=8)
        for x, y, bw, bh, _ in boxes[1:n]:
            blocked[y:y + bh, x:x + bw] = 255
        self.blocked = blocked > 0
        self.allowed = cv2.bitwise_not(blocked)

    def contains(self, pts: np.ndarray) -> np.ndarray:
        """Which of pts (N,2, processed-image coordinates) lie in a fixed region."""
        if len(pts) == 0:
            return np.zeros(0, bool)
        h, w = self.shape
        u = np.clip(np.round(pts[:, 0]).astype(np.int64), 0, w - 1)
        v = np.clip(np.round(pts[:, 1]).astype(np.int64), 0, h - 1)
        return self.blocked[v, u]


class FixedRegionFilter:
    """The tracks fixed in the image and those inside fixed regions, dropped frame by frame
    (off with tracking.static_scene_motion_px 0), and the regions kept from detection."""

    def __init__(self, camera: CameraModel, config: TrackingConfig, preprocessor: Preprocessor, min_distance: float):
        self.camera = camera
        self.config = config
        self.preprocessor = preprocessor
        self.min_distance = min_distance  # radius of the disc a fixed track blocks (detection's spacing)
        downscale = preprocessor.downscale
        self.regions = FixedRegions(preprocessor.shape, FIXED_MAX_CHANGE, FIXED_FRAMES, FIXED_MARGIN_PX / downscale,
                                    FIXED_MIN_MOTION_PX / downscale)
        self.ids: set[int] = set()  # tracks found fixed in the image: none of their rows is output
        self._flow_grid: tuple[np.ndarray, np.ndarray] | None = None  # rotation_flow's nodes, raw and undistorted

    def scene_motion(self, uv_prev: np.ndarray, R: np.ndarray | None) -> np.ndarray:
        """How far rotation R moves scene points at undistorted uv_prev (N,2) in the image, processed px.
        Measured in the image the tracks move in (distorted), as a fixed track's drift is: in undistorted
        pixels a wide-angle lens's edge moves tan(angle) times more (a fisheye's corner, 70-85 deg off the
        axis, by 10-100 times), and tracks there, moving a pixel, were taken for fixed ones."""
        if R is None or len(uv_prev) == 0:
            return np.zeros(len(uv_prev))
        camera = self.camera
        with np.errstate(invalid="ignore"):  # a point the rotation takes behind the camera: NaN, no motion
            moved = np.linalg.norm(camera.distort(camera.rotate_undistorted(uv_prev, R)) - camera.distort(uv_prev),
                                   axis=1)
        return np.nan_to_num(moved / self.preprocessor.downscale, nan=0.0, posinf=0.0)

    def rotation_flow(self, R: np.ndarray | None) -> np.ndarray | None:
        """How far rotation R moves the scene at each node of a coarse grid over the processed image
        (processed px; rows x cols = FLOW_GRID), for the pixel evidence of fixed regions; None without a
        rotation."""
        if R is None:
            return None
        if self._flow_grid is None:
            h, w = self.preprocessor.shape
            rows, cols = FLOW_GRID
            u, v = np.meshgrid(np.linspace(0, w - 1, cols), np.linspace(0, h - 1, rows))
            raw = self.preprocessor.to_full(np.stack([u.ravel(), v.ravel()], axis=1))
            with np.errstate(invalid="ignore"):
                self._flow_grid = (raw, self.camera.undistort(raw))
        raw, uv = self._flow_grid
        with np.errstate(invalid="ignore"):
            moved = np.linalg.norm(self.camera.distort(self.camera.rotate_undistorted(uv, R)) - raw, axis=1)
        return np.nan_to_num(moved / self.preprocessor.downscale, nan=0.0).reshape(FLOW_GRID).astype(np.float32)

    def drop_fixed_tracks(self, live: LiveTracks, scene_motion: np.ndarray) -> tuple[LiveTracks, int]:
        """Drop tracks that stay put in the image while the camera's rotation moves the scene there (a
        text overlay, the vehicle's own body in view): they follow the camera, not the world, and would
        poison the back end. Their place is blocked for detection from then on. `scene_motion`: how far
        this frame's rotation moved each live track's scene point (processed px). The rotation, not the
        median track: a translating camera leaves the scene near its focus of expansion put in the image
        as well, and a flying platform moves forward for seconds. Returns (the tracks kept, how many were
        dropped)."""
        tc = self.config
        if tc.static_scene_motion_px <= 0 or len(live) == 0:
            return live, 0
        live.scene_path += scene_motion
        # the farthest from birth, not the distance now: a scene point's image motion under a wobbling
        # camera (or one turning to look at it while flying past: fixation) comes back where it was
        live.max_drift = np.maximum(live.max_drift, np.linalg.norm(live.pts - live.birth_pts, axis=1))
        downscale = self.preprocessor.downscale
        fixed = ((live.scene_path * downscale > tc.static_scene_motion_px)
                 & (live.max_drift * downscale < FIXED_MAX_MOTION_PX))
        if not fixed.any():
            return live, 0
        self.regions.block_points(live.pts[fixed], self.min_distance)
        self.ids.update(live.ids[fixed].tolist())
        return live.select(~fixed), int(fixed.sum())

    def drop(self, live: LiveTracks, scene_motion: np.ndarray, image: np.ndarray, R: np.ndarray | None
             ) -> tuple[LiveTracks, int]:
        """A new frame `image` with its live tracks (scene_motion as for drop_fixed_tracks; R: the camera's
        rotation since the previous frame, or None): the tracks fixed in the image dropped, the frame's
        pixel evidence added, the tracks inside fixed regions dropped. Returns (the tracks kept, how many
        were dropped)."""
        live, dropped = self.drop_fixed_tracks(live, scene_motion)
        if self.config.static_scene_motion_px > 0:
            self.regions.update(image, self.rotation_flow(R))
            inside = self.regions.contains(live.pts)
            if inside.any():
                live = live.select(~inside)
                dropped += int(inside.sum())
        return live, dropped

    def select_output(self, tracks: Tracks) -> Tracks:
        """The keyframe observations to output (undistorted): none of a track found fixed in the image (an
        overlay was never a scene point, not even before it was found), and none inside a region found fixed
        later on (under an overlay: corrupted by it)."""
        tracks = tracks.select(~np.isin(tracks.feature_id, np.fromiter(self.ids, np.int64)))
        return tracks.select(~self.regions.contains(self.preprocessor.to_processed(self.camera.distort(tracks.uv))))
