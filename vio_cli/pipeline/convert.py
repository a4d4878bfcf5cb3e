"""`vio convert`: a ROS bag -> a EuRoC ASL folder (imu0, cam0 images, ground truth), in one pass over the
bag for all topics, the images' PNGs encoded and written by a few threads (OpenCV's encoder and file
writes release the GIL) behind a bounded queue (memory stays flat however long the bag), all into a
staging folder renamed into place at the end (a failure or Ctrl-C leaves no half-written dataset)."""

from __future__ import annotations

import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vio_cli.io.atomic import atomic_output_dir, check_output_dir
from vio_cli.io.bag import BagDataset, compressed_extension, raw_image_pixels
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import (
    AslLayout,
    format_camera_csv,
    format_camera_sensor_yaml,
    format_groundtruth_csv,
    format_imu_csv,
    format_imu_sensor_yaml,
)
from vio_cli.pipeline.hooks import SILENT, Hooks

PNG_COMPRESSION_DEFAULT = 0
PNG_COMPRESSION_LEVELS = range(10)


@dataclass(frozen=True)
class ConvertRun:
    bag: BagDataset
    out_dir: Path
    imu_samples: int
    images: int
    image_bytes: int
    groundtruth_poses: int
    seconds: float

    def describe(self) -> str:
        b = self.bag
        gt = (f"{self.groundtruth_poses} ground-truth poses from {b.groundtruth_topic} "
              f"({b.groundtruth_velocity_source()}; biases zero: a bag does not carry them)"
              if self.groundtruth_poses else "no ground truth")
        mb = self.image_bytes / 1e6
        return (f"{self.imu_samples} IMU samples from {b.imu_topic}, {self.images} images from {b.image_topic} "
                f"({mb:.1f} MB), {gt}; {b.clock} clock; -> {self.out_dir} in {self.seconds:.1f} s "
                f"({mb / max(self.seconds, 1e-9):.0f} MB/s of images)")


def _image_file(msg, compressed: bool) -> tuple[str, bytes | np.ndarray]:
    """(file extension, what to write): a compressed image's bytes as they are (PNG or JPEG: no
    re-encoding, no loss, and the folder's reader decodes the very bytes the bag held), a raw image's
    pixels (mono8, mono16, bgr8; rgb8 as bgr8, OpenCV's order) as a lossless PNG."""
    if compressed:
        data = np.asarray(msg.data, dtype=np.uint8)
        return compressed_extension(data), data.tobytes()
    return ".png", raw_image_pixels(msg)


def _png_params(level: int) -> list[int]:
    """OpenCV's PNG options for a zlib `level` (0-9; every level is lossless). Level 0 stores the rows
    unfiltered (0.4 ms per 752x480 frame, the raw size); above, the 'sub' filter alone rather than
    libpng's adaptive choice of all five per row: about half the encoding time for a few % more bytes
    (measured in benchmarks/bench_bag.py's docstring)."""
    import cv2

    params = [cv2.IMWRITE_PNG_COMPRESSION, level]
    if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.11; before, libpng's adaptive filters
        params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE if level == 0 else cv2.IMWRITE_PNG_FILTER_SUB]
    return params


def _write_image(path: Path, content: bytes | np.ndarray, png_params: list[int]) -> int:
    """Write one image file (in a worker thread); the bytes of image data it holds."""
    import cv2

    if isinstance(content, bytes):
        path.write_bytes(content)
        return len(content)
    ok, png = cv2.imencode(".png", content, png_params)
    if not ok:
        raise ValueError(f"cannot encode a {content.shape} {content.dtype} image as PNG")
    path.write_bytes(png.data)
    return content.nbytes


def convert_bag(bag: str | Path, out_dir: str | Path, *, imu_topic: str | None = None,
                image_topic: str | None = None, groundtruth_topic: str | None = None, calibration=(),
                clock: str = "header", png_compression: int = PNG_COMPRESSION_DEFAULT, workers: int = 2,
                hooks: Hooks = SILENT) -> ConvertRun:
    """Write `bag` as the EuRoC ASL folder `out_dir` (which must not exist yet, or be empty).
    png_compression: zlib level 0-9 of the raw images' PNGs; workers: threads encoding and writing them
    (at most 4 * workers images wait for them, the bound on memory)."""
    if png_compression not in PNG_COMPRESSION_LEVELS:
        raise ValueError(f"png_compression must be 0-9, got {png_compression}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    started = time.perf_counter()
    out_dir = Path(out_dir)
    check_output_dir(out_dir.parent)
    ds = BagDataset(bag, imu_topic=imu_topic, image_topic=image_topic, groundtruth_topic=groundtruth_topic,
                    calibration=calibration, clock=clock)
    imu_sensor = ds.imu_sensor()  # a missing calibration stops here, before anything is read or written
    ds.file("camera_sensor")
    has_groundtruth = ds.has_groundtruth()
    topic = ds.image_topic
    compressed = ds.topics[topic][0].endswith("CompressedImage")
    total = ds.topics[topic][1]
    png_params = _png_params(png_compression)
    with atomic_output_dir(out_dir) as staging, ThreadPoolExecutor(workers) as pool:
        layout = AslLayout(staging / "mav0")
        images = layout.camera_images()
        images.mkdir(parents=True)
        layout.imu_csv.parent.mkdir(parents=True)
        t_cam, names, n_bytes = [], [], 0
        pending: deque = deque()

        def wait_oldest() -> None:
            nonlocal n_bytes
            try:
                n_bytes += pending.popleft().result()
            except OSError as err:
                raise InputError(out_dir, f"cannot write images here: {err.strerror or err}") from None
            except ValueError as err:
                raise InputError(ds.root, f"topic {topic}: {err}") from None

        try:
            hooks.progress("converting", 0, total, "")
            for k, (t, msg) in enumerate(ds.image_messages(with_imu_and_groundtruth=True)):
                if t_cam and t <= t_cam[-1]:
                    clock_name = "header stamp" if clock == "header" else "receive time"
                    raise InputError(ds.root, f"topic {topic}: {clock_name} {t} of message {k + 1} is not after "
                                              f"the previous one ({t_cam[-1]})")
                try:
                    ext, content = _image_file(msg, compressed)
                except ValueError as err:
                    raise InputError(ds.root, f"topic {topic}: message {k + 1}: {err}") from None
                name = f"{t}{ext}"
                pending.append(pool.submit(_write_image, images / name, content, png_params))
                while len(pending) > 4 * workers:
                    wait_oldest()
                t_cam.append(t)
                names.append(name)
                if (k + 1) % 10 == 0 or k + 1 == total:
                    rate = n_bytes / 1e6 / max(time.perf_counter() - started, 1e-9)
                    hooks.progress("converting", k + 1, total, f"{rate:5.0f} MB/s")
            while pending:
                wait_oldest()
        finally:  # an error: the queued images are not written (the staging folder goes anyway)
            for future in pending:
                future.cancel()
        if len(t_cam) < 2:
            raise InputError(ds.root, f"topic {topic}: fewer than 2 images ({len(t_cam)})")
        imu = ds.imu()  # read in the same pass as the images
        groundtruth = ds.groundtruth() if has_groundtruth else None
        t_cam = np.asarray(t_cam, dtype=np.int64)
        camera = ds.camera_sensor_at_rate_of(t_cam)
        source = f"converted by vio convert from {Path(bag).name}"
        layout.imu_csv.write_text(format_imu_csv(imu))
        layout.imu_sensor.write_text(format_imu_sensor_yaml(imu_sensor, f"{source}, topic {ds.imu_topic}"))
        layout.camera_csv().write_text(format_camera_csv(t_cam, names))
        layout.camera_sensor().write_text(format_camera_sensor_yaml(camera, f"{source}, topic {topic}"))
        if groundtruth is not None:
            # EuRoC's columns: p, q, v, bg, ba; v from the odometry twist or by central differences
            # (BagDataset.groundtruth), the biases zero (`--init groundtruth` then starts from zero biases)
            layout.groundtruth_csv.parent.mkdir(parents=True)
            layout.groundtruth_csv.write_text(format_groundtruth_csv(groundtruth))
    return ConvertRun(ds, out_dir, len(imu), len(t_cam), n_bytes, 0 if groundtruth is None else len(groundtruth),
                      time.perf_counter() - started)
