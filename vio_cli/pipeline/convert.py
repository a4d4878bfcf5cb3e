"""`vio convert`: a ROS bag -> a EuRoC ASL folder (imu0, cam0 images, ground truth), in one stream over
the images, written into a staging folder renamed into place at the end (a failure or Ctrl-C leaves no
half-written dataset)."""

from __future__ import annotations

import time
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


def convert_bag(bag: str | Path, out_dir: str | Path, *, imu_topic: str | None = None,
                image_topic: str | None = None, groundtruth_topic: str | None = None, calibration=(),
                clock: str = "header", hooks: Hooks = SILENT) -> ConvertRun:
    """Write `bag` as the EuRoC ASL folder `out_dir` (which must not exist yet, or be empty)."""
    import cv2

    started = time.perf_counter()
    out_dir = Path(out_dir)
    check_output_dir(out_dir.parent)
    ds = BagDataset(bag, imu_topic=imu_topic, image_topic=image_topic, groundtruth_topic=groundtruth_topic,
                    calibration=calibration, clock=clock)
    imu_sensor = ds.imu_sensor()  # a missing calibration stops here, before anything is read or written
    ds.file("camera_sensor")
    imu = ds.imu()
    groundtruth = ds.groundtruth() if ds.has_groundtruth() else None
    topic = ds.image_topic
    compressed = ds.topics[topic][0].endswith("CompressedImage")
    total = ds.topics[topic][1]
    with atomic_output_dir(out_dir) as staging:
        layout = AslLayout(staging / "mav0")
        images = layout.camera_images()
        images.mkdir(parents=True)
        layout.imu_csv.parent.mkdir(parents=True)
        t_cam, names, n_bytes = [], [], 0
        hooks.progress("converting", 0, total, "")
        for k, (t, msg) in enumerate(ds.image_messages()):
            if t_cam and t <= t_cam[-1]:
                clock_name = "header stamp" if clock == "header" else "receive time"
                raise InputError(ds.root, f"topic {topic}: {clock_name} {t} of message {k + 1} is not after the "
                                          f"previous one ({t_cam[-1]})")
            try:
                ext, content = _image_file(msg, compressed)
            except ValueError as err:
                raise InputError(ds.root, f"topic {topic}: message {k + 1}: {err}") from None
            name = f"{t}{ext}"
            if isinstance(content, bytes):
                (images / name).write_bytes(content)
                n_bytes += len(content)
            else:
                # PNG level 1: lossless like any level, a third of level 3's time for 10-20 % more bytes
                if not cv2.imwrite(str(images / name), content, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
                    raise InputError(out_dir, "cannot write images here")
                n_bytes += content.nbytes
            t_cam.append(t)
            names.append(name)
            if (k + 1) % 10 == 0 or k + 1 == total:
                rate = n_bytes / 1e6 / max(time.perf_counter() - started, 1e-9)
                hooks.progress("converting", k + 1, total, f"{rate:5.0f} MB/s")
        if len(t_cam) < 2:
            raise InputError(ds.root, f"topic {topic}: fewer than 2 images ({len(t_cam)})")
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
