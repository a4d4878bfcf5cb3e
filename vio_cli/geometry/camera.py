"""Camera models: pinhole intrinsics K with radial-tangential (EuRoC) or equidistant (TUM-VI fisheye)
distortion, or none. The one implementation for the front end and the simulator.

Pixel convention (OpenCV's): the centre of pixel (column u, row v) is at (u, v); u = fu x + cu for the
normalised image point x = X / Z. *Undistorted pixels* are the pixels an ideal pinhole camera with the
same K would see: the contract of tracks.csv and what the back end's Cal3_S2 smart factors expect.
Only feature coordinates are undistorted, never whole images.

cv2.undistortPoints' fixed-point iteration leaves ~0.5 px in EuRoC's corners with its default 5
iterations and diverges in the periphery of wide, strongly distorted lenses, so radial-tangential
points are undistorted by Newton's method on the forward model (compiled), which converges to machine
precision in a few steps everywhere. The equidistant model uses OpenCV's fisheye functions.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

if TYPE_CHECKING:
    from vio_cli.data import CameraSensor

NEWTON_STEPS = 20


@numba.njit(cache=True, fastmath=False)
def _radtan_distort(x: float, y: float, k1: float, k2: float, p1: float, p2: float):
    """OpenCV's radial-tangential model on a normalised point, with its 2x2 Jacobian."""
    r2 = x * x + y * y
    radial = 1.0 + k1 * r2 + k2 * r2 * r2
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    dradial = 2.0 * k1 + 4.0 * k2 * r2  # d radial / dx = dradial * x
    j00 = radial + x * dradial * x + 2.0 * p1 * y + 6.0 * p2 * x
    j01 = x * dradial * y + 2.0 * p1 * x + 2.0 * p2 * y
    j10 = y * dradial * x + 2.0 * p1 * x + 2.0 * p2 * y
    j11 = radial + y * dradial * y + 6.0 * p1 * y + 2.0 * p2 * x
    return xd, yd, j00, j01, j10, j11


@numba.njit(cache=True)
def _radtan_distort_points(xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    out = np.empty_like(xy)
    for i in range(xy.shape[0]):
        xd, yd, _, _, _, _ = _radtan_distort(xy[i, 0], xy[i, 1], d[0], d[1], d[2], d[3])
        out[i, 0], out[i, 1] = xd, yd
    return out


@numba.njit(cache=True)
def _radtan_undistort_points(xy_d: np.ndarray, d: np.ndarray, steps: int = NEWTON_STEPS) -> np.ndarray:
    """Newton's method on distort(x) = x_d, from x = x_d, per point until converged."""
    out = np.empty_like(xy_d)
    for i in range(xy_d.shape[0]):
        tx, ty = xy_d[i, 0], xy_d[i, 1]
        x, y = tx, ty
        for _ in range(steps):
            xd, yd, j00, j01, j10, j11 = _radtan_distort(x, y, d[0], d[1], d[2], d[3])
            rx, ry = xd - tx, yd - ty
            if abs(rx) < 1e-15 and abs(ry) < 1e-15:
                break
            det = j00 * j11 - j01 * j10
            x -= (j11 * rx - j01 * ry) / det
            y -= (j00 * ry - j10 * rx) / det
        out[i, 0], out[i, 1] = x, y
    return out


def _fisheye_criteria():
    import cv2

    return (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)


def _fisheye_distort(xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.fisheye.distortPoints(xy.reshape(-1, 1, 2), np.eye(3), d).reshape(-1, 2)


def _fisheye_undistort(xy_d: np.ndarray, d: np.ndarray) -> np.ndarray:
    import cv2

    out = cv2.fisheye.undistortPoints(xy_d.reshape(-1, 1, 2), np.eye(3), d, criteria=_fisheye_criteria())
    return out.reshape(-1, 2)


@dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics K plus a distortion model, for one image resolution."""

    K: np.ndarray  # 3x3
    distortion_model: str  # one of vio_cli.data.sensors.DISTORTION_MODELS
    distortion: np.ndarray  # (4,) k1 k2 p1 p2 (radial-tangential) or k1 k2 k3 k4 (equidistant)
    resolution: tuple[int, int]  # width, height

    @classmethod
    def from_sensor(cls, sensor: "CameraSensor") -> "CameraModel":
        return cls(K=sensor.K, distortion_model=sensor.distortion_model,
                   distortion=np.asarray(sensor.distortion_coefficients, dtype=float),
                   resolution=tuple(sensor.resolution))

    @property
    def width(self) -> int:
        return int(self.resolution[0])

    @property
    def height(self) -> int:
        return int(self.resolution[1])

    @property
    def has_distortion(self) -> bool:
        """Whether the lens moves points off their pinhole pixels: an equidistant (fisheye) lens always
        does (r = f theta, not f tan theta, even with k1..k4 = 0)."""
        if self.distortion_model == "equidistant":
            return True
        return self.distortion_model != "none" and bool(np.any(self.distortion != 0.0))

    @functools.cached_property
    def K_inv(self) -> np.ndarray:
        return np.linalg.inv(self.K)

    # -- the normalised image plane (any leading shape (..., 2))

    def normalized_to_pixels(self, xy: np.ndarray) -> np.ndarray:
        fu, fv, cu, cv = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        return np.stack([fu * xy[..., 0] + cu, fv * xy[..., 1] + cv], axis=-1)

    def pixels_to_normalized(self, uv: np.ndarray) -> np.ndarray:
        fu, fv, cu, cv = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        return np.stack([(uv[..., 0] - cu) / fu, (uv[..., 1] - cv) / fv], axis=-1)

    def distort_normalized(self, xy: np.ndarray) -> np.ndarray:
        """Ideal normalised points -> where the lens puts them (normalised, distorted)."""
        return self._each_point(xy, _radtan_distort_points, _fisheye_distort)

    def undistort_normalized(self, xy_d: np.ndarray) -> np.ndarray:
        """Inverse of distort_normalized."""
        return self._each_point(xy_d, _radtan_undistort_points, _fisheye_undistort)

    def _each_point(self, xy: np.ndarray, radtan, equidistant) -> np.ndarray:
        """The lens model's function on every point of xy (..., 2): radtan(points, coefficients) or
        equidistant(points, coefficients) on the (N, 2) rows; the identity without distortion."""
        xy = np.asarray(xy, dtype=np.float64)
        if self.distortion_model == "none" or xy.size == 0:
            return xy.copy()
        flat = np.ascontiguousarray(xy.reshape(-1, 2))
        model = equidistant if self.distortion_model == "equidistant" else radtan
        return model(flat, self.distortion).reshape(xy.shape)

    # -- pixels

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """Raw (distorted) pixels (N,2) -> undistorted pixels under the same K (N,2)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        if len(uv) == 0 or self.distortion_model == "none":
            return uv.copy()
        if self.distortion_model == "equidistant":
            import cv2

            return cv2.fisheye.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.distortion, P=self.K,
                                               criteria=_fisheye_criteria()).reshape(-1, 2)
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        xy_d = (uv - [cx, cy]) / [fx, fy]
        xy = _radtan_undistort_points(np.ascontiguousarray(xy_d), self.distortion)
        return xy * [fx, fy] + [cx, cy]

    def distort(self, uv_undistorted: np.ndarray) -> np.ndarray:
        """Undistorted pixels (N,2) -> raw pixels (N,2): where the point appears in the real image."""
        uv = np.asarray(uv_undistorted, dtype=np.float64).reshape(-1, 2)
        if len(uv) == 0 or self.distortion_model == "none":
            return uv.copy()
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        x = (uv[:, 0] - cx) / fx
        y = (uv[:, 1] - cy) / fy
        xd = self.distort_normalized(np.stack([x, y], axis=1))
        return np.stack([fx * xd[:, 0] + cx, fy * xd[:, 1] + cy], axis=1)

    def project(self, X_C: np.ndarray, distorted: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) and depths (...) of camera-frame points (..., 3); undistorted (pinhole)
        unless `distorted`, which applies the lens model (where the point is in the image)."""
        X_C = np.asarray(X_C, dtype=np.float64)
        depth = X_C[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = X_C[..., :2] / depth[..., None]
        if distorted and self.has_distortion:
            xy = self.distort_normalized(xy)
        return self.normalized_to_pixels(xy), depth

    def inside(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Pixels at least `margin` inside the image."""
        u, v = uv[..., 0], uv[..., 1]
        return (u >= margin) & (u <= self.width - 1 - margin) & (v >= margin) & (v <= self.height - 1 - margin)

    def bearings(self, uv_undistorted: np.ndarray) -> np.ndarray:
        """Undistorted pixels (N,2) -> unit bearing vectors (N,3) in the camera frame."""
        uv = np.asarray(uv_undistorted, dtype=np.float64).reshape(-1, 2)
        f = np.column_stack([uv, np.ones(len(uv))]) @ self.K_inv.T
        return f / np.linalg.norm(f, axis=1, keepdims=True)

    def rotate_undistorted(self, uv_undistorted: np.ndarray, R_C1C2: np.ndarray) -> np.ndarray:
        """Where points at infinity seen at `uv` in camera C1 appear in camera C2.

        The infinite homography H = K R_C1C2^T K^-1 (a bearing f1 in C1 is R_C2C1 f1 in C2);
        exact for distant points, and the translation-free part of the motion otherwise.
        """
        uv = np.asarray(uv_undistorted, dtype=np.float64).reshape(-1, 2)
        H = self.K @ R_C1C2.T @ self.K_inv
        h = np.column_stack([uv, np.ones(len(uv))]) @ H.T
        return h[:, :2] / h[:, 2:3]
