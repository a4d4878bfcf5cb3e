"""Ground truth (or any estimated state sequence): body pose, velocity and IMU biases over time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.geometry import so3
from vio_cli.geometry.quaternion import quat_wxyz_to_rotation, rotation_to_quat_wxyz


@dataclass(frozen=True)
class GroundTruth:
    """The body (= IMU) frame's pose, velocity and biases in the world, EuRoC's ground-truth columns."""

    t_ns: np.ndarray
    p: np.ndarray  # (N,3) position of the body in the world
    q_wxyz: np.ndarray  # (N,4) orientation R_WB, w first
    v: np.ndarray  # (N,3) world velocity
    bg: np.ndarray  # (N,3) gyroscope bias
    ba: np.ndarray  # (N,3) accelerometer bias

    @property
    def R(self) -> np.ndarray:
        return quat_wxyz_to_rotation(self.q_wxyz)

    def __len__(self) -> int:
        return len(self.t_ns)

    def covers(self, t_ns) -> np.ndarray:
        """Which of the times t_ns lie inside the span of the samples."""
        t_ns = np.asarray(t_ns, dtype=np.int64)
        return (t_ns >= self.t_ns[0]) & (t_ns <= self.t_ns[-1])


def central_difference_velocity(t_ns: np.ndarray, p: np.ndarray) -> np.ndarray:
    """World velocity from positions alone (motion capture, pose topics): central differences
    (p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1}) inside, one-sided at the two ends. Differences of
    integer ns times: float64 of absolute ns stamps would lose ~256 ns."""
    t_s = (np.asarray(t_ns, dtype=np.int64) - int(t_ns[0])).astype(float) * 1e-9
    return np.gradient(np.asarray(p, dtype=float), t_s, axis=0)


def groundtruth_from_poses(t_ns, p, q_wxyz, v=None) -> GroundTruth:
    """Ground truth from poses only (a motion-capture file, a bag's pose topic): the velocity `v` when
    the source gives it, else by central differences; the biases are unknown there: zero."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    p = np.asarray(p, dtype=float)
    v = central_difference_velocity(t_ns, p) if v is None else np.asarray(v, dtype=float)
    zeros = np.zeros_like(p)
    return GroundTruth(t_ns=t_ns, p=p, q_wxyz=np.asarray(q_wxyz, dtype=float), v=v, bg=zeros, ba=zeros.copy())


def interpolate_groundtruth(gt: GroundTruth, t_ns) -> GroundTruth:
    """The ground truth at times t_ns (inside its span): position, velocity and biases linearly,
    rotation along the geodesic R_a Exp(s Log(R_a^T R_b)) between the neighbouring samples."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    a = np.clip(np.searchsorted(gt.t_ns, t_ns, side="right") - 1, 0, len(gt) - 2)
    # fractions from integer ns differences: float64 of absolute ns stamps would lose ~256 ns
    s = ((t_ns - gt.t_ns[a]).astype(float) / (gt.t_ns[a + 1] - gt.t_ns[a]).astype(float))[:, None]
    R = gt.R
    R_t = R[a] @ so3.exp(s * so3.log(np.einsum("nji,njk->nik", R[a], R[a + 1])))

    def lerp(x):
        return x[a] * (1.0 - s) + x[a + 1] * s

    return GroundTruth(t_ns=t_ns, p=lerp(gt.p), q_wxyz=rotation_to_quat_wxyz(R_t), v=lerp(gt.v),
                       bg=lerp(gt.bg), ba=lerp(gt.ba))
