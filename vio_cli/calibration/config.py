"""Camera-IMU calibration configuration (configs/calibrate.yaml spells every key out)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from vio_cli.config import bounded, positive


@dataclass(frozen=True)
class PairConfig:
    """Which frame pairs give a visual rotation."""

    # pair frame k with frame k + pair_spacing (of the frames kept after dropping repeats); 1 = consecutive
    # frames: pairs do not overlap, so their errors are independent (the stated uncertainty assumes so)
    pair_spacing: int = 1
    frame_stride: int = 1  # use every frame_stride-th frame of cam0/data.csv
    # a frame whose image differs from the previous one by at most this mean absolute grey level is a
    # repeat (a frame sent twice, with a later timestamp): it is dropped, its content is the earlier time's
    repeat_max_mean_abs_diff: float = 0.5
    min_common_features: int = 20  # fewer features tracked through both frames: skip the pair
    min_inliers: int = 15  # fewer RANSAC inliers: skip the pair
    # pairs whose visual rotation is smaller carry little information about R_BC: skipped
    min_rotation_deg: float = bounded(0.5, 0, 180, unit='deg')

    def validate(self) -> None:
        if self.pair_spacing < 1 or self.frame_stride < 1:
            raise ValueError("pair_spacing", "pair_spacing and frame_stride must be at least 1")
        if self.repeat_max_mean_abs_diff < 0:
            raise ValueError("repeat_max_mean_abs_diff", "must be >= 0")
        if self.min_inliers < 5 or self.min_common_features < self.min_inliers:
            raise ValueError("min_inliers", "needs 5 <= min_inliers <= min_common_features")


@dataclass(frozen=True)
class VisualRotationConfig:
    # rotation-only: 2-point RANSAC + Kabsch on the bearings (exact when the translation between the
    # frames is negligible against the depth); essential: 5-point RANSAC (cv2.findEssentialMat +
    # recoverPose; degenerate without translation); auto: both, and the essential matrix's rotation
    # only where it explains clearly more correspondences (parallax that a pure rotation cannot fit)
    method: Literal["auto", "rotation-only", "essential"] = "rotation-only"
    threshold_px: float = positive(1.0, 1000, 'px')  # inlier threshold (undistorted pixels)
    ransac_iterations: int = 200  # rotation-only hypotheses (2 points each)
    confidence: float = 0.999  # essential-matrix RANSAC
    # auto: take the essential matrix's rotation when the rotation-only fit keeps fewer than this
    # fraction of the essential matrix's inliers
    auto_inlier_fraction: float = 0.9
    # ... and only if its rotation is within this angle of the rotation-only one (else it is degenerate)
    auto_max_disagreement_deg: float = 2.0
    seed: int = bounded(0, 0, 2**32 - 1)  # RANSAC sampling

    def validate(self) -> None:
        if self.ransac_iterations < 1:
            raise ValueError("ransac_iterations", "must be at least 1")
        if not 0 < self.confidence < 1:
            raise ValueError("confidence", "must be in (0, 1)")
        if not 0 < self.auto_inlier_fraction <= 1:
            raise ValueError("auto_inlier_fraction", "must be in (0, 1]")
        if self.auto_max_disagreement_deg <= 0:
            raise ValueError("auto_max_disagreement_deg", "must be positive")


@dataclass(frozen=True)
class AlignmentConfig:
    """The rotation R_BC, the time offset and the gyro bias from the pairs' rotations."""

    # the grid search spans [-max_offset_s, +max_offset_s] (t_imu = t_cam + offset)
    max_offset_s: float = bounded(0.1, 0, 10, unit='s')
    # grid spacing; Gauss-Newton refines the best grid point to sub-millisecond
    grid_step_s: float = positive(0.002, 1, 's')
    # grid cost: mean of the smallest grid_trim_fraction of the squared residuals (robust to bad pairs)
    grid_trim_fraction: float = 0.8
    # gyro bias: auto = the mean over a still start of imu0 if there is one, else estimated jointly;
    # static-start = the still start's mean (error without one, not refined); estimate = jointly with
    # R_BC and the offset; none = zero
    gyro_bias: Literal["auto", "static-start", "estimate", "none"] = "auto"
    # the rotation-only visual model reads the camera's displacement by the body's rotation (the lever
    # arm between camera and rotation centre) as extra rotation, in proportion to lever arm / depth:
    # estimate that proportion (3 numbers, vio_cli.calibration.align.parallax_rotation) with the rest
    estimate_parallax: bool = True
    max_iterations: int = 20  # Gauss-Newton
    # robust weights on a pair's residual norm: Huber beyond huber_k robust sigmas (sigma = 1.4826 MAD of
    # the residual components; the norm of a 3-D Gaussian exceeds 2.8 sigma 5 % of the time, so good
    # pairs keep weight 1), weight 0 beyond outlier_k sigmas
    huber_k: float = 3.0
    outlier_k: float = 6.0

    def validate(self) -> None:
        if not 0 < self.grid_trim_fraction <= 1:
            raise ValueError("grid_trim_fraction", "must be in (0, 1]")
        if self.max_iterations < 1:
            raise ValueError("max_iterations", "must be at least 1")
        if self.huber_k <= 0 or self.outlier_k <= self.huber_k:
            raise ValueError("huber_k", "needs 0 < huber_k < outlier_k")


@dataclass(frozen=True)
class ChecksConfig:
    """When to refuse: the motion must determine the answer."""

    min_pairs: int = 20  # fewer usable pairs: refuse
    # the rotation of R_BC about an axis a is fixed by the pairs' rotation components perpendicular to a:
    # refuse when the RMS of those (over the pairs, the least excited axis) is below this
    min_axis_excitation_deg: float = 0.5
    # rotation angles do not depend on R_BC: the gyro's angle over a pair must match the camera's.
    # Refuse when their median ratio is off by more than this fraction (wrong units, wrong stream)
    max_angle_ratio_error: float = 0.25

    def validate(self) -> None:
        if self.min_pairs < 3:
            raise ValueError("min_pairs", "must be at least 3")
        if self.min_axis_excitation_deg < 0:
            raise ValueError("min_axis_excitation_deg", "must be >= 0")
        if self.max_angle_ratio_error <= 0:
            raise ValueError("max_angle_ratio_error", "must be positive")


@dataclass(frozen=True)
class CalibrateConfig:
    pairs: PairConfig = field(default_factory=PairConfig)
    visual: VisualRotationConfig = field(default_factory=VisualRotationConfig)
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    checks: ChecksConfig = field(default_factory=ChecksConfig)
    # the front end (configs/frontend.yaml's keys) as KEY=VALUE overrides of its defaults; the rotation
    # is what is unknown, so the tracker gets no gyro prediction (and hence no two-point RANSAC)
    frontend_overrides: tuple[str, ...] = ("tracking.use_gyro=false", "outliers.method=five-point",
                                           "detection.max_features=200")

    def validate(self) -> None:
        for item in self.frontend_overrides:
            if "=" not in item:
                raise ValueError("frontend_overrides", f"expected KEY=VALUE, got {item!r}")
