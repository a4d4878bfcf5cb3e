"""TUM trajectory files: one pose per line, ``timestamp tx ty tz qx qy qz qw`` (seconds, w last)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.geometry.quaternion import quat_wxyz_to_rotation, rotation_to_quat_wxyz, wxyz_to_xyzw, xyzw_to_wxyz
from vio_cli.io.atomic import atomic_write_text
from vio_cli.io.csvtable import read_numeric_table
from vio_cli.io.errors import InputError


@dataclass(frozen=True)
class TumTrajectory:
    """Poses T_WB at times t_s (seconds): positions p (N,3), rotations R (N,3,3)."""

    t_s: np.ndarray
    p: np.ndarray
    R: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)


def read_tum(path: str | Path) -> TumTrajectory:
    path = Path(path)
    t, rest, lines = read_numeric_table(path, 8, delimiter=None, int_first=False)
    q_xyzw = rest[:, 3:7]
    norm = np.linalg.norm(q_xyzw, axis=1)
    bad = np.abs(norm - 1.0) > 1e-3
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(path, f"quaternion is not unit (norm {norm[k]:.6f})", line=int(lines[k]))
    return TumTrajectory(t_s=t.astype(float), p=rest[:, 0:3].copy(),
                         R=quat_wxyz_to_rotation(xyzw_to_wxyz(q_xyzw / norm[:, None])))


def format_tum(t_s: np.ndarray, p: np.ndarray, R: np.ndarray) -> str:
    q = wxyz_to_xyzw(rotation_to_quat_wxyz(R))
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for ti, pi, qi in zip(t_s, p, q):
        lines.append(f"{ti:.9f} " + " ".join(f"{x:.9f}" for x in pi) + " " + " ".join(f"{x:.9f}" for x in qi))
    return "\n".join(lines) + "\n"


def write_tum(path: str | Path, t_s: np.ndarray, p: np.ndarray, R: np.ndarray) -> None:
    atomic_write_text(path, format_tum(t_s, p, R))
