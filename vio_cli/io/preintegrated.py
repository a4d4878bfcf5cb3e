"""The .npz file of preintegrated measurements (vio_cli.data.Preintegrated).

The file is the contract between `vio preintegrate`, `vio optimize` and users' own
scripts ("vio-preintegrated/1"):

    format            "vio-preintegrated/1"
    t_i_ns, t_j_ns    (K,) int64 keyframe times       dt            (K,) float64 seconds
    dR (K,3,3)   dv (K,3)   dp (K,3)                 the preintegrated measurements of eq. 35-37
    cov (K,9,9)       covariance of [dphi, dv, dp], in that order (eq. 63)
    bias_gyro, bias_acc (K,3)                        the bias estimate the integration used
    dR_dbg, dv_dbg, dv_dba, dp_dbg, dp_dba (K,3,3)   the bias Jacobians (after eq. 69)
    gravity (3,)      world gravity vector used
    num_samples (K,)  int64, IMU samples (including interpolated end points) per interval
    noise             (4,) gyro/acc noise density, gyro/acc random walk used for cov
"""

from __future__ import annotations

import zipfile
import zlib
from dataclasses import fields
from pathlib import Path

import numpy as np

from vio_cli.data import Preintegrated
from vio_cli.data.ranges import ACC_BIAS_M_S2, GRAVITY_M_S2, GYRO_BIAS_RAD_S
from vio_cli.io.atomic import atomic_savez
from vio_cli.io.errors import InputError

FORMAT = "vio-preintegrated/1"


# per-interval arrays: shape after the leading K
_SHAPES = {"t_i_ns": (), "t_j_ns": (), "dt": (), "dR": (3, 3), "dv": (3,), "dp": (3,), "cov": (9, 9),
           "bias_gyro": (3,), "bias_acc": (3,), "dR_dbg": (3, 3), "dv_dbg": (3, 3), "dv_dba": (3, 3),
           "dp_dbg": (3, 3), "dp_dba": (3, 3), "num_samples": ()}
_INTEGER_ARRAYS = ("t_i_ns", "t_j_ns", "num_samples")
# shared arrays: their full shape
_SHARED_SHAPES = {"gravity": (3,), "noise": (4,)}


def save_preintegrated(path: str | Path, pre: Preintegrated) -> None:
    arrays = {f.name: np.asarray(getattr(pre, f.name)) for f in fields(pre)}
    atomic_savez(path, format=np.array(FORMAT), **arrays)


def load_preintegrated(path: str | Path) -> Preintegrated:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a plain .npy array
            raise InputError(path, f"is a single array (.npy), not a {FORMAT} .npz archive")
        with loaded as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise InputError(path, f"not a readable .npz file: {exc}") from None
    fmt = str(data.get("format", ""))
    if fmt != FORMAT:
        raise InputError(path, f"format is {fmt!r}, expected {FORMAT!r}")
    missing = [f.name for f in fields(Preintegrated) if f.name not in data]
    if missing:
        raise InputError(path, f"missing array '{missing[0]}'")
    for name in list(_SHAPES) + list(_SHARED_SHAPES):
        if data[name].dtype.kind not in "fiu":
            raise InputError(path, f"array '{name}' is not numeric (dtype {data[name].dtype})")
        if name in _INTEGER_ARRAYS and data[name].dtype.kind not in "iu":
            # nanosecond times and sample counts are integers (a float64 time loses the nanoseconds)
            raise InputError(path, f"array '{name}' must hold integers, has dtype {data[name].dtype}")
        if data[name].dtype.kind == "f" and data[name].dtype.itemsize < 8:
            # what the back end computes with (numpy's linear algebra refuses float16)
            data[name] = data[name].astype(np.float64)
    if data["dt"].ndim != 1:
        raise InputError(path, f"array 'dt' must be one-dimensional, has shape {data['dt'].shape}")
    K = len(data["dt"])
    expected = {name: (K,) + shape for name, shape in _SHAPES.items()} | _SHARED_SHAPES
    for name, shape in expected.items():
        if data[name].shape != shape:
            raise InputError(path, f"array '{name}' has shape {data[name].shape}, expected {shape}")
        if not np.all(np.isfinite(data[name])):
            raise InputError(path, f"array '{name}' has NaN or infinite values")
    if np.any(data["dt"] <= 0) or np.any(data["t_j_ns"] <= data["t_i_ns"]):
        k = int(np.argmax((data["dt"] <= 0) | (data["t_j_ns"] <= data["t_i_ns"])))
        raise InputError(path, f"interval {k} has no positive duration")
    if np.any(data["noise"] <= 0):
        raise InputError(path, f"array 'noise' must be positive densities, got {data['noise'].tolist()}")
    if np.any(data["num_samples"] < 2):
        k = int(np.argmax(data["num_samples"] < 2))
        raise InputError(path, f"interval {k} has {data['num_samples'][k]} IMU samples (num_samples): at least "
                               f"its two ends are needed")
    problem = GRAVITY_M_S2.problem(float(np.linalg.norm(data["gravity"])))
    if problem is not None:
        raise InputError(path, f"array 'gravity': its magnitude {problem}")
    for name, rng in (("bias_gyro", GYRO_BIAS_RAD_S), ("bias_acc", ACC_BIAS_M_S2)):
        if K and (problem := rng.problem(tuple(data[name].ravel().tolist()))) is not None:
            raise InputError(path, f"array '{name}' {problem}")
    dR = data["dR"]
    orth = np.abs(dR @ np.swapaxes(dR, -1, -2) - np.eye(3)).max(axis=(1, 2)) if K else np.zeros(0)
    if np.any(orth > 1e-6) or np.any(np.linalg.det(dR) < 0):
        k = int(np.argmax((orth > 1e-6) | (np.linalg.det(dR) < 0)))
        raise InputError(path, f"dR of interval {k} is not a rotation matrix")
    cov = data["cov"]
    if K and (np.abs(cov - np.swapaxes(cov, -1, -2)).max() > 1e-9 * max(1.0, np.abs(cov).max())
              or np.any(np.linalg.eigvalsh(cov)[:, 0] < -1e-12 * np.abs(cov).max(axis=(1, 2)))):
        raise InputError(path, "array 'cov' must hold symmetric positive semi-definite matrices")
    return Preintegrated(**{f.name: data[f.name] for f in fields(Preintegrated)})
