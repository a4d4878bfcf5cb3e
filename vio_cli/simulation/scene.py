"""The simulated world and camera: a box-shaped room with landmarks on its walls (paper Fig. 5),
and a pinhole camera with radial-tangential distortion mounted at T_BC on the body.

Pixel convention (OpenCV's): the centre of pixel (column u, row v) is at (u, v); a pixel
coordinate is u = fu x + cu for the normalised image point x = X / Z.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.simulation.config import CameraSimConfig, RoomConfig


@dataclass(frozen=True)
class CameraModel:
    width: int
    height: int
    fu: float
    fv: float
    cu: float
    cv: float
    distortion: np.ndarray  # (4,) k1, k2, p1, p2
    R_BC: np.ndarray  # camera orientation in the body frame
    t_BC: np.ndarray  # camera position in the body frame

    @classmethod
    def from_config(cls, cam: CameraSimConfig, T_BC: tuple[float, ...] | None = None) -> "CameraModel":
        T = np.asarray(cam.T_BC if T_BC is None else T_BC, dtype=float).reshape(4, 4)
        fu, fv, cu, cv = cam.intrinsics
        return cls(width=int(cam.resolution[0]), height=int(cam.resolution[1]), fu=fu, fv=fv, cu=cu, cv=cv,
                   distortion=np.asarray(cam.distortion, dtype=float), R_BC=T[:3, :3].copy(), t_BC=T[:3, 3].copy())

    @property
    def T_BC(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R_BC, self.t_BC
        return T

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fu, 0.0, self.cu], [0.0, self.fv, self.cv], [0.0, 0.0, 1.0]])

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.distortion != 0.0))

    def camera_pose(self, R_WB: np.ndarray, p_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R_WC, p_WC) of the camera for body poses (R_WB, p_WB): T_WC = T_WB T_BC."""
        return R_WB @ self.R_BC, p_WB + R_WB @ self.t_BC

    @staticmethod
    def world_to_camera(R_WC: np.ndarray, p_WC: np.ndarray, X_W: np.ndarray) -> np.ndarray:
        """X_C = R_WC^T (X_W - p_WC). One pose (3,3),(3,) with X_W (L,3) -> (L,3); K poses
        (K,3,3),(K,3) with X_W (L,3) -> (K,L,3)."""
        d = X_W[..., None, :, :] - p_WC[..., None, :] if R_WC.ndim == 3 else X_W - p_WC
        return np.einsum("...ji,...lj->...li", R_WC, d) if R_WC.ndim == 3 else d @ R_WC

    def distort(self, xy: np.ndarray) -> np.ndarray:
        """Radial-tangential distortion of normalised image points (EuRoC/OpenCV k1, k2, p1, p2)."""
        k1, k2, p1, p2 = self.distortion
        x, y = xy[..., 0], xy[..., 1]
        r2 = x * x + y * y
        radial = 1.0 + k1 * r2 + k2 * r2 * r2
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return np.stack([xd, yd], axis=-1)

    def undistort(self, xy_d: np.ndarray, iterations: int = 30) -> np.ndarray:
        """Inverse of `distort` by Newton's method with the analytic 2x2 Jacobian (converges to ~1e-14
        inside the image for EuRoC-like coefficients)."""
        if not self.has_distortion:
            return np.array(xy_d, dtype=float)
        k1, k2, p1, p2 = self.distortion
        xy = np.array(xy_d, dtype=float)
        for _ in range(iterations):
            x, y = xy[..., 0], xy[..., 1]
            r2 = x * x + y * y
            radial = 1.0 + k1 * r2 + k2 * r2 * r2
            dradial = 2.0 * k1 + 4.0 * k2 * r2  # d radial / d(r2) * 2
            res = self.distort(xy) - xy_d
            j11 = radial + x * dradial * x + 2.0 * p1 * y + 6.0 * p2 * x
            j12 = x * dradial * y + 2.0 * p1 * x + 2.0 * p2 * y
            j21 = y * dradial * x + 2.0 * p1 * x + 2.0 * p2 * y
            j22 = radial + y * dradial * y + 6.0 * p1 * y + 2.0 * p2 * x
            det = j11 * j22 - j12 * j21
            step_x = (j22 * res[..., 0] - j12 * res[..., 1]) / det
            step_y = (-j21 * res[..., 0] + j11 * res[..., 1]) / det
            xy[..., 0] -= step_x
            xy[..., 1] -= step_y
            if max(np.abs(step_x).max(initial=0.0), np.abs(step_y).max(initial=0.0)) < 1e-15:
                break
        return xy

    def normalized_to_pixels(self, xy: np.ndarray) -> np.ndarray:
        return np.stack([self.fu * xy[..., 0] + self.cu, self.fv * xy[..., 1] + self.cv], axis=-1)

    def pixels_to_normalized(self, uv: np.ndarray) -> np.ndarray:
        return np.stack([(uv[..., 0] - self.cu) / self.fu, (uv[..., 1] - self.cv) / self.fv], axis=-1)

    def project(self, X_C: np.ndarray, distorted: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (..., 2) and depths (...) of camera-frame points; undistorted (pinhole) unless
        `distorted`, which applies the radial-tangential model of the rendered images."""
        depth = X_C[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = X_C[..., :2] / depth[..., None]
        if distorted and self.has_distortion:
            xy = self.distort(xy)
        return self.normalized_to_pixels(xy), depth

    def inside(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        u, v = uv[..., 0], uv[..., 1]
        return (u >= margin) & (u <= self.width - 1 - margin) & (v >= margin) & (v <= self.height - 1 - margin)


@dataclass(frozen=True)
class Room:
    """Axis-aligned box [lo, hi] in the world frame. Faces 0-3 are the walls (-x, +x, -y, +y),
    4 the floor, 5 the ceiling."""

    lo: np.ndarray
    hi: np.ndarray

    @classmethod
    def from_config(cls, room: RoomConfig, center_xy: tuple[float, float]) -> "Room":
        cx, cy = center_xy
        return cls(lo=np.array([cx - room.half_size, cy - room.half_size, room.floor_z]),
                   hi=np.array([cx + room.half_size, cy + room.half_size, room.ceiling_z]))

    # per face: the axis it is normal to, whether it lies at lo (0) or hi (1), and its two in-plane axes
    FACES = ((0, 0, 1, 2), (0, 1, 1, 2), (1, 0, 0, 2), (1, 1, 0, 2), (2, 0, 0, 1), (2, 1, 0, 1))

    def face_extent(self, face: int) -> tuple[float, float]:
        _, _, a, b = self.FACES[face]
        return float(self.hi[a] - self.lo[a]), float(self.hi[b] - self.lo[b])

    def intersect(self, origin: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """First hit of rays from inside the box: (points (N,3), ray parameter (N,), face index (N,)).

        From inside, the ray leaves through the face whose bound it reaches first along each axis
        (t = (bound - o) / d with the bound on the side d points to); the exit is the minimum over axes.
        """
        d = np.asarray(direction, dtype=float)
        o = np.broadcast_to(np.asarray(origin, dtype=float), d.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(d > 0, self.hi, self.lo)
            t_axis = np.where(d != 0, (bound - o) / d, np.inf)
        axis = np.argmin(t_axis, axis=-1)
        t = np.take_along_axis(t_axis, axis[..., None], axis=-1)[..., 0]
        side = np.take_along_axis(d, axis[..., None], axis=-1)[..., 0] > 0
        face = 2 * axis + side.astype(int)
        points = o + t[..., None] * d
        return points, t, face

    def contains(self, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
        return np.all((p > self.lo + margin) & (p < self.hi - margin), axis=-1)


def make_landmarks(room: Room, wall_density: float, floor_ceiling_density: float,
                   rng: np.random.Generator) -> np.ndarray:
    """Landmarks uniformly at random on the faces of the room (count = density x area per face)."""
    points = []
    for face, (normal_axis, at_hi, a, b) in enumerate(Room.FACES):
        density = wall_density if face < 4 else floor_ceiling_density
        ea, eb = room.face_extent(face)
        n = int(round(density * ea * eb))
        if n == 0:
            continue
        P = np.empty((n, 3))
        P[:, normal_axis] = room.hi[normal_axis] if at_hi else room.lo[normal_axis]
        P[:, a] = room.lo[a] + rng.uniform(0.0, ea, n)
        P[:, b] = room.lo[b] + rng.uniform(0.0, eb, n)
        points.append(P)
    return np.concatenate(points) if points else np.zeros((0, 3))
