"""Writing ROS bags with `rosbags`: a recording's messages (IMU, images, poses) built from our types, for
ROS 1 (.bag), ROS 2 sqlite3 and ROS 2 MCAP. The tests write EuRoC folders into bags with it, the
benchmark its large synthetic bag."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

STORAGES = ("ros1", "sqlite3", "mcap")


class BagWriter:
    """A bag being written: `with BagWriter(path, storage) as bag: bag.imu(...); bag.image(...)`."""

    def __init__(self, path: str | Path, storage: str = "ros1"):
        from rosbags.typesys import Stores, get_typestore

        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {STORAGES}, got {storage!r}")
        self.path, self.storage = Path(path), storage
        self.ros1 = storage == "ros1"
        self.typestore = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        self.types = self.typestore.types
        self._connections: dict = {}
        self._seq = 0

    def __enter__(self) -> "BagWriter":
        if self.ros1:
            from rosbags.rosbag1 import Writer

            self._writer = Writer(self.path)
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            plugin = StoragePlugin.SQLITE3 if self.storage == "sqlite3" else StoragePlugin.MCAP
            self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        self._writer.open()
        return self

    def __exit__(self, *exc) -> None:
        self._writer.close()

    def _header(self, t_ns: int, frame_id: str):
        stamp = self.types["builtin_interfaces/msg/Time"](sec=int(t_ns) // 1_000_000_000,
                                                          nanosec=int(t_ns) % 1_000_000_000)
        Header = self.types["std_msgs/msg/Header"]
        if self.ros1:
            self._seq += 1
            return Header(seq=self._seq, stamp=stamp, frame_id=frame_id)
        return Header(stamp=stamp, frame_id=frame_id)

    def write(self, topic: str, msg, receive_t_ns: int) -> None:
        msgtype = msg.__msgtype__
        if topic not in self._connections:
            self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
        data = (self.typestore.serialize_ros1(msg, msgtype) if self.ros1
                else self.typestore.serialize_cdr(msg, msgtype))
        self._writer.write(self._connections[topic], int(receive_t_ns), data)

    def _vector3(self, xyz):
        return self.types["geometry_msgs/msg/Vector3"](x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))

    def _quaternion(self, q_wxyz):
        return self.types["geometry_msgs/msg/Quaternion"](x=float(q_wxyz[1]), y=float(q_wxyz[2]), z=float(q_wxyz[3]),
                                                          w=float(q_wxyz[0]))

    def imu_message(self, t_ns: int, gyro, acc, frame_id: str = "imu"):
        zeros = np.zeros(9)
        return self.types["sensor_msgs/msg/Imu"](
            header=self._header(t_ns, frame_id), orientation=self._quaternion((1.0, 0.0, 0.0, 0.0)),
            orientation_covariance=np.array([-1.0] + [0.0] * 8),  # -1: no orientation estimate (REP 145)
            angular_velocity=self._vector3(gyro), angular_velocity_covariance=zeros,
            linear_acceleration=self._vector3(acc), linear_acceleration_covariance=zeros.copy())

    def image_message(self, t_ns: int, pixels: np.ndarray, encoding: str | None = None, frame_id: str = "cam0"):
        """sensor_msgs/Image of `pixels`: (h, w) uint8 mono8, (h, w) uint16 mono16, (h, w, 3) bgr8."""
        pixels = np.ascontiguousarray(pixels)
        if encoding is None:
            encoding = {(2, "uint8"): "mono8", (2, "uint16"): "mono16", (3, "uint8"): "bgr8"}[(pixels.ndim,
                                                                                              pixels.dtype.name)]
        if encoding == "rgb8":
            pixels = np.ascontiguousarray(pixels[:, :, ::-1])
        h, w = pixels.shape[:2]
        data = pixels.astype("<u2").view(np.uint8).reshape(-1) if pixels.dtype == np.uint16 else pixels.reshape(-1)
        return self.types["sensor_msgs/msg/Image"](header=self._header(t_ns, frame_id), height=h, width=w,
                                                   encoding=encoding, is_bigendian=0, step=data.size // h, data=data)

    def compressed_image_message(self, t_ns: int, data: bytes, image_format: str, frame_id: str = "cam0"):
        return self.types["sensor_msgs/msg/CompressedImage"](header=self._header(t_ns, frame_id), format=image_format,
                                                             data=np.frombuffer(data, dtype=np.uint8))

    def pose_message(self, t_ns: int, p, q_wxyz, msgtype: str, v_body=None, frame_id: str = "world",
                     child_frame_id: str = "body"):
        """A pose as geometry_msgs/PoseStamped, TransformStamped or nav_msgs/Odometry (twist: v_body,
        the velocity in the child frame, ROS's convention)."""
        header = self._header(t_ns, frame_id)
        T = self.types
        if msgtype.endswith("TransformStamped"):
            return T["geometry_msgs/msg/TransformStamped"](
                header=header, child_frame_id=child_frame_id,
                transform=T["geometry_msgs/msg/Transform"](translation=self._vector3(p),
                                                           rotation=self._quaternion(q_wxyz)))
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]),
                                                                                 z=float(p[2])),
                                           orientation=self._quaternion(q_wxyz))
        if msgtype.endswith("PoseStamped"):
            return T["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
        twist = T["geometry_msgs/msg/Twist"](linear=self._vector3(np.zeros(3) if v_body is None else v_body),
                                             angular=self._vector3(np.zeros(3)))
        return T["nav_msgs/msg/Odometry"](
            header=header, child_frame_id=child_frame_id,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def write_dataset_bag(dataset, path: str | Path, storage: str = "ros1", *,
                      groundtruth_type: str = "nav_msgs/msg/Odometry", imu_topic: str = "/imu0",
                      image_topic: str = "/cam0/image_raw",
                      groundtruth_topic: str = "/groundtruth", compressed: bool = False,
                      image_encoding: str | None = None,
                      frames: Iterable[tuple[int, np.ndarray]] | None = None) -> Path:
    """A vio_cli Dataset (a EuRoC folder) written as a bag: imu0 as sensor_msgs/Imu, cam0's images as
    sensor_msgs/Image (or CompressedImage PNGs, the files' bytes), the ground truth as `groundtruth_type`.
    Header stamps are the dataset's times (cam0's on its own clock, as in its data.csv); receive times
    the same, so that the messages are in bag order."""
    import cv2

    from vio_cli.geometry.quaternion import quat_wxyz_to_rotation

    imu = dataset.imu()
    cam = dataset.camera_frames()
    offset_ns = int(round(dataset.camera_sensor().time_offset_s * 1e9))
    with BagWriter(path, storage) as bag:
        for t, w, a in zip(imu.t_ns, imu.gyro, imu.acc):
            bag.write(imu_topic, bag.imu_message(int(t), w, a), int(t))
        if frames is None:
            frames = ((int(t) - offset_ns, cam.folder / name) for t, name in zip(cam.t_ns, cam.filenames))
        for t_cam, image in frames:
            if compressed:
                msg = bag.compressed_image_message(t_cam, Path(image).read_bytes(), "png")
            else:
                pixels = image if isinstance(image, np.ndarray) else cv2.imread(str(image), cv2.IMREAD_UNCHANGED)
                msg = bag.image_message(t_cam, pixels, image_encoding)
            bag.write(image_topic, msg, t_cam)
        if dataset.has_groundtruth():
            gt = dataset.groundtruth()
            v_body = np.einsum("nji,nj->ni", quat_wxyz_to_rotation(gt.q_wxyz), gt.v)  # R^T v: the child frame's
            for k, t in enumerate(gt.t_ns):
                bag.write(groundtruth_topic, bag.pose_message(int(t), gt.p[k], gt.q_wxyz[k], groundtruth_type,
                                                              v_body[k]), int(t))
    return Path(path)
