"""The simulated world and camera: a box-shaped room with landmarks on its walls (paper Fig. 5),
and a camera (vio_cli.geometry.camera: pinhole with radial-tangential distortion, or equidistant
fisheye) mounted at T_BC on the body."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.data import CameraSensor
from vio_cli.geometry.camera import CameraModel
from vio_cli.simulation.config import CameraSimConfig, RoomConfig


def camera_sensor_from_config(cam: CameraSimConfig, T_BC: tuple[float, ...] | None = None) -> CameraSensor:
    """The calibration of the simulated camera (written to cam0/sensor.yaml): the config's
    intrinsics and distortion (radial-tangential for camera_model pinhole, equidistant for the
    fisheye), mounted at T_BC (the config's unless given)."""
    M = np.asarray(cam.T_BC if T_BC is None else T_BC, dtype=float).reshape(4, 4)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = M[:3, :3], M[:3, 3]
    return CameraSensor(resolution=(int(cam.resolution[0]), int(cam.resolution[1])), intrinsics=cam.intrinsics,
                        distortion_model="equidistant" if cam.camera_model == "equidistant" else "radial-tangential",
                        distortion_coefficients=tuple(float(x) for x in cam.distortion), T_BS=T,
                        rate_hz=float(cam.rate_hz))


@dataclass(frozen=True)
class MountedCamera:
    """A camera model mounted at T_BC (its pose in the body frame)."""

    model: CameraModel
    R_BC: np.ndarray
    t_BC: np.ndarray

    @classmethod
    def from_sensor(cls, sensor: CameraSensor) -> "MountedCamera":
        T = np.asarray(sensor.T_BS, dtype=float)
        return cls(model=CameraModel.from_sensor(sensor), R_BC=T[:3, :3].copy(), t_BC=T[:3, 3].copy())

    @property
    def T_BC(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R_BC, self.t_BC
        return T

    def camera_pose(self, R_WB: np.ndarray, p_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R_WC, p_WC) of the camera for body poses (R_WB, p_WB): T_WC = T_WB T_BC."""
        return R_WB @ self.R_BC, p_WB + R_WB @ self.t_BC

    @staticmethod
    def world_to_camera(R_WC: np.ndarray, p_WC: np.ndarray, X_W: np.ndarray) -> np.ndarray:
        """X_C = R_WC^T (X_W - p_WC). One pose (3,3),(3,) with X_W (L,3) -> (L,3); K poses
        (K,3,3),(K,3) with X_W (L,3) -> (K,L,3)."""
        d = X_W[..., None, :, :] - p_WC[..., None, :] if R_WC.ndim == 3 else X_W - p_WC
        return np.einsum("...ji,...lj->...li", R_WC, d) if R_WC.ndim == 3 else d @ R_WC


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
