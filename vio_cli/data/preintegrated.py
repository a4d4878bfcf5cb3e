"""The preintegrated IMU measurements of K keyframe intervals (Sec. VI), as `vio preintegrate` writes
them (vio_cli.io.preintegrated) and the back end reads them."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class Preintegrated:
    """Per interval k = [t_i, t_j]: the measurements of eq. 35-37, their covariance (eq. 63) and the
    bias Jacobians (after eq. 69), about the bias estimate the integration used."""

    t_i_ns: np.ndarray  # (K,) int64
    t_j_ns: np.ndarray  # (K,) int64
    dt: np.ndarray  # (K,) s
    dR: np.ndarray  # (K,3,3)
    dv: np.ndarray  # (K,3)
    dp: np.ndarray  # (K,3)
    cov: np.ndarray  # (K,9,9) of [dphi, dv, dp], in frame i
    bias_gyro: np.ndarray  # (K,3)
    bias_acc: np.ndarray  # (K,3)
    dR_dbg: np.ndarray  # (K,3,3)
    dv_dbg: np.ndarray
    dv_dba: np.ndarray
    dp_dbg: np.ndarray
    dp_dba: np.ndarray
    gravity: np.ndarray  # (3,) world gravity vector used
    num_samples: np.ndarray  # (K,) sample instants in [t_i, t_j], interpolated ends included
    noise: np.ndarray  # (4,) gyro/acc noise density, gyro/acc random walk

    # the arrays shared by all intervals (the others have K as their first axis)
    SHARED = ("gravity", "noise")

    def __len__(self) -> int:
        return len(self.dt)

    def interval(self, k: int) -> "Preintegrated":
        """The k-th interval as a Preintegrated of length 1 (gravity and noise shared)."""
        return self.intervals(slice(k, k + 1))

    def intervals(self, which: slice) -> "Preintegrated":
        """The intervals `which` (a slice) as a Preintegrated (gravity and noise shared)."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        for name, value in kw.items():
            if name not in self.SHARED:
                kw[name] = value[which]
        return Preintegrated(**kw)

    @property
    def keyframe_times_ns(self) -> np.ndarray:
        """t_i of every interval and t_j of the last (the keyframes of contiguous intervals)."""
        return np.concatenate([self.t_i_ns[:1], self.t_j_ns]).astype(np.int64)
