"""Image regions that do not move with the scene: text overlays burnt into the video (a phone app's
banner, a timestamp), the vehicle's own body or a lens mount in view.

Features there follow the camera, not the world, and would poison the back end; KLT on scene points
passing under an overlay is corrupted by it too. Two kinds of evidence mark such a region, both only
while the camera moves (the median track moves in the image):
- pixels: a textured pixel (a grey-level gradient of at least MIN_GRADIENT) whose grey level stays the
  same over `frames` consecutive moving frames (on a quarter-resolution copy, which averages sensor
  noise away). Texture is required because a uniform wall stays the same too, without being in front
  of the camera;
- tracks: a track that stays put while the scene moves (FeatureTracker._reject_static) blocks a disc
  around itself.
The union, grown by `margin_px` (a KLT window must not overlap it), is where nothing is detected and
where tracks end.
"""

from __future__ import annotations

import cv2
import numpy as np

SCALE = 4  # the pixel evidence is gathered at 1 / SCALE resolution
MIN_GRADIENT = 12.0  # grey levels per (quarter-resolution) pixel: text, edges, corners; not a plain wall


class StaticRegions:
    def __init__(self, shape: tuple[int, int], max_change: float, frames: int, margin_px: float):
        h, w = shape
        self.shape = shape
        self.small_shape = (max(h // SCALE, 1), max(w // SCALE, 1))
        self.max_change = max_change
        self.frames = frames
        self.margin = max(int(round(margin_px)), 0)
        self.unchanged = np.zeros(self.small_shape, np.uint16)  # consecutive moving frames without change
        self.points = np.zeros(shape, np.uint8)  # 255 in discs around static tracks
        self.previous: np.ndarray | None = None
        self.blocked = np.zeros(shape, bool)  # True: static (no detection, tracks end)
        self.allowed = np.full(shape, 255, np.uint8)  # detection mask: 0 where blocked

    def _small(self, image: np.ndarray) -> np.ndarray:
        return cv2.resize(image, (self.small_shape[1], self.small_shape[0]), interpolation=cv2.INTER_AREA)

    def update(self, image: np.ndarray, camera_moving: bool) -> None:
        """Add the evidence of a new (processed) frame; `camera_moving`: the scene moved in the image
        since the previous one."""
        small = self._small(image).astype(np.int16)
        changed_map = False
        if self.previous is not None and camera_moving:
            gx = cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3) / 8.0
            gy = cv2.Sobel(small, cv2.CV_32F, 0, 1, ksize=3) / 8.0
            textured = gx * gx + gy * gy >= MIN_GRADIENT * MIN_GRADIENT
            same = (np.abs(small - self.previous) <= self.max_change) & textured
            was = self.unchanged >= self.frames
            self.unchanged = np.where(same, np.minimum(self.unchanged + 1, 60000), 0).astype(np.uint16)
            changed_map = bool(np.any(was != (self.unchanged >= self.frames)))
        self.previous = small
        if changed_map:
            self._rebuild()

    def block_points(self, pts: np.ndarray, radius: float) -> None:
        """Static tracks at pts (N,2), processed-image coordinates."""
        r = max(int(round(radius)), 1)
        for u, v in pts:
            cv2.circle(self.points, (int(round(u)), int(round(v))), r, 255, thickness=-1)
        if len(pts):
            self._rebuild()

    def _rebuild(self) -> None:
        h, w = self.shape
        pixels = cv2.resize((self.unchanged >= self.frames).astype(np.uint8) * 255, (w, h),
                            interpolation=cv2.INTER_NEAREST)
        blocked = np.maximum(pixels, self.points)
        if self.margin > 0:
            k = 2 * self.margin + 1
            blocked = cv2.dilate(blocked, np.ones((k, k), np.uint8))
        self.blocked = blocked > 0
        self.allowed = np.where(self.blocked, 0, 255).astype(np.uint8)

    def contains(self, pts: np.ndarray) -> np.ndarray:
        """Which of pts (N,2, processed-image coordinates) lie in a static region."""
        if len(pts) == 0:
            return np.zeros(0, bool)
        h, w = self.shape
        u = np.clip(np.round(pts[:, 0]).astype(np.int64), 0, w - 1)
        v = np.clip(np.round(pts[:, 1]).astype(np.int64), 0, h - 1)
        return self.blocked[v, u]
