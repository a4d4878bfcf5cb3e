"""Write outputs to a temporary file beside the target, then rename (no half-written files).

os.replace is atomic on POSIX within one filesystem, so a reader (or a Makefile
pipeline checking timestamps) sees either the old file, the complete new one, or none.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

import numpy as np

from vio_cli.io.errors import InputError

# mkstemp creates files readable by the owner only; outputs get the usual permissions
_UMASK = os.umask(0)
os.umask(_UMASK)


def ensure_output_dir(folder: str | Path) -> Path:
    """Create an output folder (and its parents); InputError naming it when that is impossible."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(folder, f"cannot create the output folder: {exc.strerror or exc}") from None
    return folder


def check_output_dir(folder: str | Path) -> Path:
    """InputError now if `folder` could not be created later (a file in the way), creating nothing:
    lets a long computation fail before it starts rather than at the end."""
    folder = Path(folder)
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(folder, f"cannot create the output folder: {probe} is not a folder")
    if not os.access(probe, os.W_OK):
        raise InputError(folder, f"cannot create the output folder: {probe} is not writable")
    return folder


@contextlib.contextmanager
def atomic_output(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto `path` on success.

    On any exception (including KeyboardInterrupt) the temporary file is removed and
    the target is left untouched.
    """
    path = Path(path)
    ensure_output_dir(path.parent)
    if path.is_dir():
        raise InputError(path, "output path is a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix or ".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(path, f"cannot write here: {exc.strerror or exc}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with contextlib.suppress(FileNotFoundError):
            os.chmod(tmp_path, 0o666 & ~_UMASK)
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def atomic_savez(path: str | Path, **arrays) -> None:
    """np.savez_compressed through a temporary file (np.savez appends .npz to names without it)."""
    with atomic_output(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)


def atomic_write_texts(texts: dict[Path, str]) -> None:
    """Write several files as one: every text goes to its temporary file first, and only when all
    are written are they renamed into place (a failure or interrupt leaves every target as it was,
    not a mix of new and old files)."""
    with contextlib.ExitStack() as stack:
        for path, text in texts.items():
            tmp = stack.enter_context(atomic_output(path))
            tmp.write_text(text)


def write_files(folder: str | Path, files: dict[str, bytes]) -> list[Path]:
    """Write files (name -> bytes) into folder, each atomically; returns their paths."""
    folder = ensure_output_dir(folder)
    written = []
    for name, data in files.items():
        with atomic_output(folder / name) as tmp:
            tmp.write_bytes(data)
        written.append(folder / name)
    return written


@contextlib.contextmanager
def atomic_output_dir(path: str | Path) -> Iterator[Path]:
    """Yield a staging folder beside `path`; rename it onto `path` (which must not exist, or be an empty
    folder) on success, so that a folder of many files appears complete or not at all.

    On any exception (including KeyboardInterrupt) the staging folder and all it holds are removed.
    """
    import shutil

    path = Path(path)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise InputError(path, "exists already (and is not an empty folder); remove it or choose another")
    ensure_output_dir(path.parent)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-", dir=path.parent))
    except OSError as exc:
        raise InputError(path, f"cannot write here: {exc.strerror or exc}") from None
    try:
        yield staging
        os.chmod(staging, 0o777 & ~_UMASK)
        if path.is_dir():
            path.rmdir()
        os.replace(staging, path)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def dataset_files(dataset) -> list[Path]:
    """The files a Dataset reads (its `file(part)` for every part), for refuse_writing_over_inputs."""
    out = []
    for part in ("imu", "imu_sensor", "camera_frames", "camera_sensor", "groundtruth"):
        try:
            out.append(Path(dataset.file(part)))
        except (KeyError, ValueError, InputError):  # not a file of this dataset (a bag's missing calibration:
            continue  # the command says so itself, in its own order)
    return out


def refuse_writing_over_inputs(outputs, inputs) -> None:
    """InputError naming the output when it is one of the command's inputs (the same file once links and
    relative paths are resolved): a command never writes over what it reads."""
    def resolved(p) -> Path:
        return Path(os.path.realpath(os.path.abspath(p)))

    sources = {resolved(p): Path(p) for p in inputs if p is not None}
    for out in outputs:
        src = sources.get(resolved(out))
        if src is not None:
            raise InputError(out, f"is an input of this command ({src}); write the output elsewhere")
