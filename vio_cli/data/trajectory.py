"""A sequence of body poses in the world, as TUM trajectory files hold them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Trajectory:
    """Poses T_WB at times t_s (seconds): positions p (N,3), rotations R (N,3,3)."""

    t_s: np.ndarray
    p: np.ndarray
    R: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)
