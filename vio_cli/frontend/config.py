"""Front-end configuration (configs/frontend.yaml is generated from it: `make configs`).

The front end's fixed parameters are constants beside their code in vio_cli/frontend/: the KLT windows
and re-tries (klt.py), anchoring (anchoring.py), blur, CLAHE and repeated frames (preprocess.py), fixed
regions (fixed_regions.py), the gyro check (prediction.py), the keyframe policy's thresholds
(keyframes.py), detection (detection.py), RANSAC (outliers.py) and when to detect (tracker.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from vio_cli.config import bounded, positive, setting


@dataclass(frozen=True)
class DetectionConfig:
    """Feature detection, only in the grid cells short of tracks."""

    detector: Literal["fast", "shi-tomasi"] = setting("fast", "corner detector (shi-tomasi: goodFeaturesToTrack)")
    max_features: int = bounded(150, 1, 100_000, doc="features tracked at most: more views for the back end, "
                                                     "more time")
    grid_cols: int = setting(8, "grid columns: each cell holds at most ceil(max_features / cells) tracks")
    grid_rows: int = setting(5, "grid rows (see grid_cols)")
    min_distance_px: float = bounded(15.0, 0, 10_000, unit='px', doc="least distance of a new feature to any other")

    def validate(self) -> None:
        if self.grid_cols < 1 or self.grid_rows < 1:
            raise ValueError("grid_cols", "grid_cols and grid_rows must be at least 1")


@dataclass(frozen=True)
class TrackingConfig:
    """KLT frame to frame, each feature predicted from the gyro or the image's motion."""

    use_gyro: bool = setting(True, "predict features from the gyro's rotation; false: no gyro (cam0 T_BS unknown)")
    gyro_bias_source: Literal["static-start", "groundtruth", "config"] = setting(
        "static-start", "the gyro bias removed: imu0's still start, the ground truth (studies) or gyro_bias")
    gyro_bias: tuple[float, float, float] = bounded((0.0, 0.0, 0.0), -10, 10, unit='rad/s',
                                                    doc="for gyro_bias_source config, or when imu0 starts moving")
    constant_velocity: bool = setting(True, "no gyro, no global_shift: predict from each feature's last velocity")
    global_shift: bool = setting(True, "no gyro: predict from the image's shift (phase correlation, blur-proof)")
    max_lost_frames: int = setting(2, "frames a track lost in view (blur) is re-tried on before it ends")
    # a second KLT pass, a fifth of the tracking's time: it catches the wrong matches of a wide search (no gyro:
    # 21 px windows from the image's shift) and of a wrong gyro's prediction (a phone's IMU that does not turn
    # with its camera, until GyroCheck drops it); a 7 px search from a gyro the images confirmed has two-point
    # RANSAC given its rotation and the keyframe anchoring (frontend.anchoring) behind it
    forward_backward: Literal["always", "unless-gyro-confirmed", "never"] = setting(
        "unless-gyro-confirmed", "frame to frame, tracks tracked back must land within 1 px of where they started: "
                                 "always, except where a gyro the images confirmed predicts them, or never")
    static_scene_motion_px: float = bounded(40.0, 0, 10_000, unit='px',
                                            doc="a track put while the rotation moves the scene this far is "
                                                "an overlay (dropped); 0: no check")

    def validate(self) -> None:
        if self.max_lost_frames < 0:
            raise ValueError("max_lost_frames", "must be >= 0")


@dataclass(frozen=True)
class OutlierConfig:
    """RANSAC on the epipolar constraint between consecutive frames."""

    method: Literal["two-point", "five-point", "none"] = setting(
        "two-point", "two-point: given the gyro's rotation; five-point: the essential matrix")
    threshold_px: float = positive(2.0, 1000, 'px', doc="largest distance to the epipolar line (a gross-error "
                                                        "filter)")


@dataclass(frozen=True)
class KeyframeConfig:
    """When a frame is a keyframe (the back end sees keyframes only).

    The back end's IMU factors span the gaps between keyframes, so a moving platform gets one at least
    every max_time_gap_s, and parallax or track loss add more; a still platform (or a camera whose IMU
    does not turn with it) gets one every still_max_time_gap_s, enough for the back end's no-motion
    factors. The first frame always is one."""

    min_tracked_fraction: float = setting(0.6, "a keyframe once fewer of the last keyframe's tracks are alive")
    max_time_gap_s: float = positive(0.2, 100_000, 's', doc="a keyframe at least this often while moving")
    still_max_time_gap_s: float = positive(1.0, 100_000, 's', doc="... and while still (no-motion factors)")

    def validate(self) -> None:
        if not 0 <= self.min_tracked_fraction <= 1:
            raise ValueError("min_tracked_fraction", "must be in [0, 1]")

    @property
    def longest_gap_s(self) -> float:
        """The longest gap between keyframes: still_max_time_gap_s, or max_time_gap_s when that is longer
        (a config from before still_max_time_gap_s, setting max_time_gap_s: 3.0, means what it did)."""
        return max(self.still_max_time_gap_s, self.max_time_gap_s)


@dataclass(frozen=True)
class ImageConfig:
    """Which frames are tracked, and how each image is prepared."""

    stride: int = setting(1, "track every stride-th frame of cam0/data.csv")
    downscale: int = setting(1, "track on images sub-sampled by 1, 2 or 4 (the output stays full-resolution)")
    max_width_px: int = bounded(800, 0, 100_000, unit='px', doc="wider images are sub-sampled further; 0: never")
    clahe: bool = setting(False, "contrast-limited histogram equalisation first (dark images)")
    normalize_radius_px: float = bounded(0.0, 0, 10_000, unit='px',
                                         doc="normalise mean and contrast over this radius (exposure changes); "
                                             "0: off")
    on_bad_image: Literal["stop", "skip"] = setting("stop", "a missing or unreadable image: an error, or skipped")
    read_ahead_frames: int = bounded(4, 0, 1000, doc="frames decoded ahead on a reader thread; 0: none")

    def validate(self) -> None:
        if self.stride < 1:
            raise ValueError("stride", "must be at least 1")
        if self.downscale not in (1, 2, 4):
            raise ValueError("downscale", "must be 1, 2 or 4")


@dataclass(frozen=True)
class FrontendConfig:
    """`vio track`: features tracked through cam0's images, keyframe observations out (tracks.csv)."""

    detection: DetectionConfig = field(default_factory=DetectionConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    outliers: OutlierConfig = field(default_factory=OutlierConfig)
    keyframes: KeyframeConfig = field(default_factory=KeyframeConfig)
    image: ImageConfig = field(default_factory=ImageConfig)
    opencv_threads: int = setting(1, "cv2.setNumThreads: 1 is fastest for a few hundred points")
