"""A camera's images on disk: listing (checking each file), decoding, with a bad-image policy."""

from __future__ import annotations

import contextlib
import queue
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, TypeVar

import cv2
import numpy as np

from vio_cli.data import CameraFrames, Frame
from vio_cli.io.atomic import atomic_output
from vio_cli.io.errors import InputError, warn_input
from vio_cli.io.png import decode_gray8_png

Warn = Callable[[str], None]
Item = TypeVar("Item")


@dataclass(frozen=True)
class FrameList:
    t_ns: np.ndarray  # (F,) int64
    paths: tuple[Path, ...]
    data_csv: Path
    # a stream's decoder (CameraFrames.images, a bag); paths then only name the frames in messages
    images: Callable | None = field(default=None, compare=False, repr=False)

    def __len__(self) -> int:
        return len(self.t_ns)


def _line_of(data_csv: Path, name: str) -> int | None:
    for n, raw in enumerate(data_csv.read_text().splitlines(), start=1):
        fields = [f.strip() for f in raw.split(",")]
        if len(fields) == 2 and fields[1] == name:
            return n
    return None


def list_frames(frames: CameraFrames, stride: int = 1, on_bad_image: str = "stop",
                warn: Warn | None = None) -> FrameList:
    """Every stride-th frame of `frames`, checking that each file exists.

    A file that does not exist stops with an InputError naming the line of the listing (data.csv)
    and the file (on_bad_image="stop") or is dropped with a warning ("skip").
    """
    data_csv = frames.source
    if frames.images is not None:  # a stream holds every frame it lists; what cannot be decoded shows when read
        t = np.asarray(frames.t_ns, dtype=np.int64)[::stride]
        if len(t) < 2:
            raise InputError(data_csv, f"fewer than 2 usable frames (found {len(t)})")
        return FrameList(t_ns=t, paths=tuple(frames.folder / name for name in frames.filenames[::stride]),
                         data_csv=data_csv, images=frames.images)
    keep_t, keep_paths = [], []
    for t, name in list(zip(frames.t_ns, frames.filenames))[::stride]:
        path = frames.folder / name
        if not path.is_file():
            problem = f"image '{name}' listed here does not exist in {frames.folder}"
            if on_bad_image == "stop":
                raise InputError(data_csv, problem, line=_line_of(data_csv, name))
            if warn is not None:
                warn(f"{data_csv}: {problem}; skipping that frame")
            continue
        keep_t.append(int(t))
        keep_paths.append(path)
    if len(keep_t) < 2:
        raise InputError(data_csv, f"fewer than 2 usable frames (found {len(keep_t)})")
    return FrameList(t_ns=np.asarray(keep_t, dtype=np.int64), paths=tuple(keep_paths), data_csv=data_csv)


def decode_image(path: Path) -> np.ndarray | None:
    """The file as 8-bit grayscale, or None if it cannot be read or decoded."""
    try:
        raw = np.fromfile(path, dtype=np.uint8)
    except OSError:
        return None
    if raw.size == 0:
        return None
    return decode_gray(raw)


def decode_gray(data: np.ndarray) -> np.ndarray | None:
    """Encoded image bytes (PNG, JPEG, ...) as 8-bit grayscale, or None if they do not decode."""
    image = decode_gray8_png(data)  # a EuRoC camera's PNG, in half OpenCV's time (vio_cli.io.png)
    if image is not None:
        return image
    # libpng reports a broken file on stderr by itself; we report it (once, naming the file) instead
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        return cv2.imdecode(data, cv2.IMREAD_GRAYSCALE)
    finally:
        cv2.utils.logging.setLogLevel(level)


def read_ahead(items: Iterator[Item], depth: int) -> Iterator[Item]:
    """`items` as they come, produced on a reader thread up to `depth` items ahead of the consumer (depth 0:
    in the consumer's thread). Decoding a PNG or JPEG (cv2.imdecode) releases the GIL, so the next frames
    decode on the other core while the front end tracks this one. What `items` raises is raised here, at
    its place in the sequence; when the consumer stops early (an error, an interrupt) the reader stops and
    closes `items` in its own thread (a bag's reader is bound to the thread that opened it)."""
    if depth <= 0:
        yield from items
        return
    slots: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()
    end = object()

    def put(entry) -> bool:
        while not stop.is_set():
            try:
                slots.put(entry, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for item in items:
                if not put((item, None)):
                    return
            put((end, None))
        except BaseException as exc:  # handed to the consumer, raised there
            put((end, exc))
        finally:
            close = getattr(items, "close", None)
            if close is not None:
                close()

    reader = threading.Thread(target=produce, name="vio-image-reader", daemon=True)
    reader.start()
    try:
        while True:
            item, exc = slots.get()
            if item is end:
                if exc is not None:
                    raise exc
                return
            yield item
    finally:
        stop.set()
        reader.join()


def iter_frames(frames: FrameList, resolution: tuple[int, int], on_bad_image: str = "stop",
                warn: Warn | None = None, read_ahead_frames: int = 0) -> Iterator[Frame]:
    """Decode the listed frames; an unreadable image stops (InputError) or is skipped with a warning.

    An image whose size differs from the calibration's resolution always stops: the intrinsics
    would not apply to it (that is a wrong dataset, not a glitch). read_ahead_frames > 0: decoded on a
    reader thread that many frames ahead (read_ahead); the checks, warnings and errors stay here, in the
    same order, so the frames and what is said about them are those of the serial reading.
    """
    width, height = resolution
    decoded = 0
    if frames.images is not None:
        for frame in _iter_stream(frames, width, height, on_bad_image, warn, read_ahead_frames):
            decoded += 1
            yield frame
    else:
        for frame in _iter_files(frames, width, height, on_bad_image, warn, read_ahead_frames):
            decoded += 1
            yield frame
    if not decoded and len(frames):
        # every image skipped (--on-bad-image skip): nothing to track, and the frame list is what to look at
        raise InputError(frames.data_csv, f"none of the {len(frames)} listed images could be read or decoded")


def _decoded_files(paths: tuple[Path, ...]) -> Iterator[tuple[np.ndarray | None, float]]:
    for path in paths:
        t0 = time.perf_counter()
        image = decode_image(path)
        yield image, (time.perf_counter() - t0) * 1e3


def _iter_files(frames: FrameList, width: int, height: int, on_bad_image: str, warn: Warn | None,
                read_ahead_frames: int = 0) -> Iterator[Frame]:
    """iter_frames on image files."""
    black: list[Path] = []
    with contextlib.closing(read_ahead(_decoded_files(frames.paths), read_ahead_frames)) as decoded:
        yield from _checked_files(frames, decoded, width, height, on_bad_image, warn, black)
    if black:
        warn_input(black[0], f"{len(black)} of {len(frames)} images are all black (no feature can be tracked "
                             f"there): a covered lens or an exposure failure?")


def _checked_files(frames: FrameList, decoded: Iterator, width: int, height: int, on_bad_image: str,
                   warn: Warn | None, black: list[Path]) -> Iterator[Frame]:
    for k, (t, path) in enumerate(zip(frames.t_ns, frames.paths)):
        if k == 0:
            check_image_format(path)
        image, decode_ms = next(decoded)
        if image is None:
            problem = "cannot read or decode the image (corrupt or not an image file)"
            if on_bad_image == "stop":
                raise InputError(path, problem)
            if warn is not None:
                warn(f"{path}: {problem}; skipping that frame")
            continue
        if image.shape != (height, width):
            raise InputError(path, f"image is {image.shape[1]}x{image.shape[0]} but cam0/sensor.yaml says "
                                   f"{width}x{height}")
        if not image.any():
            black.append(path)
        yield Frame(t_ns=int(t), image=image, decode_ms=decode_ms)


def check_image_format(path: Path) -> None:
    """Warn when a camera's image is not 8-bit grayscale (colour, 16-bit): it is tracked as 8-bit gray."""
    raw = np.fromfile(path, dtype=np.uint8) if path.is_file() else np.zeros(0, np.uint8)
    image = cv2.imdecode(raw, cv2.IMREAD_UNCHANGED) if raw.size else None
    if image is None:
        return  # said when decoded
    problems = []
    if image.ndim == 3 and image.shape[2] > 1:
        problems.append(f"a colour image ({image.shape[2]} channels)")
    if image.dtype != np.uint8:
        problems.append(f"{8 * image.dtype.itemsize}-bit")
    if problems:
        warn_input(path, f"{' and '.join(problems)}: tracked as 8-bit grayscale, as the first image (the "
                         f"front end expects a monochrome 8-bit camera)")


def _timed(stream: Iterator) -> Iterator[tuple[object, float]]:
    """(item, ms to produce it) of each of stream's items."""
    while True:
        t0 = time.perf_counter()
        item = next(stream, None)
        if item is None:
            return
        yield item, (time.perf_counter() - t0) * 1e3


def _iter_stream(frames: FrameList, width: int, height: int, on_bad_image: str, warn: Warn | None,
                 read_ahead_frames: int = 0) -> Iterator[Frame]:
    """iter_frames on a stream: the same policy and checks, each image decoded as the front end asks."""
    with contextlib.closing(read_ahead(_timed(frames.images(frames.t_ns)), read_ahead_frames)) as stream:
        yield from _checked_stream(frames, stream, width, height, on_bad_image, warn)


def _checked_stream(frames: FrameList, stream: Iterator, width: int, height: int, on_bad_image: str,
                    warn: Warn | None) -> Iterator[Frame]:
    for (t, image, problem), decode_ms in stream:
        where = f"{frames.data_csv}: frame {t}"
        if image is None:
            if on_bad_image == "stop":
                raise InputError(frames.data_csv, f"frame {t}: {problem}")
            if warn is not None:
                warn(f"{where}: {problem}; skipping that frame")
            continue
        if image.shape != (height, width):
            raise InputError(frames.data_csv, f"frame {t}: image is {image.shape[1]}x{image.shape[0]} but the "
                                              f"camera calibration says {width}x{height}")
        yield Frame(t_ns=int(t), image=image, decode_ms=decode_ms)


def write_image(path: Path, image: np.ndarray) -> None:
    """An image as a PNG (written atomically); InputError naming the folder when that fails."""
    path = Path(path)
    with atomic_output(path, suffix=".png") as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise InputError(path.parent, "cannot write images here")
