"""configs/optimize.yaml: the back end's settings (factor graph, solver, robustness limits)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from vio_cli.backend.solvers import solver_names
from vio_cli.imu.config import StaticInitConfig  # the still-period detection, shared with the front end

ImuFactorKind = Literal["ours", "gtsam"]
InitSource = Literal["groundtruth", "static"]


@dataclass(frozen=True)
class PriorConfig:
    """Sigmas of the prior on the first state (eq. 25: the prior term ||r_0||).

    Yaw and position are unobservable in VIO, so the prior must fix them; roll, pitch,
    velocity and biases are observable and get priors only as tight as the initial
    estimate deserves. Rotation sigmas are about the body axes (Pose3 tangent, rotation first).
    """

    rotation_sigma: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)  # rad
    position_sigma: float = 1e-3  # m
    velocity_sigma: float = 1e-2  # m/s
    bias_gyro_sigma: float = 5e-3  # rad/s
    bias_acc_sigma: float = 0.1  # m/s^2

    def validate(self) -> None:
        for k, v in self.__dict__.items():
            for x in (v if isinstance(v, tuple) else (v,)):
                if not x > 0:
                    raise ValueError(k, f"must be positive, got {v}")


@dataclass(frozen=True)
class VisionConfig:
    """Structureless vision factors (Sec. VII, App. D): GTSAM SmartProjectionPoseFactorCal3_S2."""

    sigma_px: float = 1.0
    # HESSIAN: Schur complement on the point (the classic form); JACOBIAN_SVD: the null-space
    # projection of App. D (eq. 99), i.e. the factor E^perp(u - F dT).
    # JACOBIAN_SVD (default) keeps the factor in Jacobian form, which QR elimination (below) needs
    # for numerical robustness; HESSIAN requires CHOLESKY.
    linearization_mode: Literal["HESSIAN", "JACOBIAN_SVD"] = "JACOBIAN_SVD"
    # a track with fewer observations adds no factor (two views are the minimum to triangulate)
    min_observations: int = 2
    # an observation more than this many keyframes after its track's previous one starts a new
    # factor (a re-detected feature, not one continuous track): re-observing a landmark a lap later
    # is a loop closure, which makes every iSAM2 update re-eliminate the trajectory in between
    # (update time growing with the trajectory). 0 = never split (one factor per feature id).
    max_track_gap: int = 5
    # a factor holds the observations of the last this many keyframes only (older ones are dropped
    # when it is rebuilt): with max_track_gap > one lap, landmarks seen again a lap later close a
    # loop to the previous lap (a local map) while each update still re-eliminates at most this
    # many keyframes, so update time stays flat. 0 = no limit.
    max_track_span: int = 0
    # a track adds its factor only once an observation lies this far (px) from its first one:
    # while the vehicle stands still (vibrating), near-zero baselines triangulate to valid but
    # wildly uncertain points whose Schur complements make the system numerically indefinite
    # (EuRoC V1_02's still start: IndeterminateLinearSystem). 0 = no gate.
    min_parallax_px: float = 5.0
    # triangulations further than this from a camera count as degenerate (zeroed factor)
    landmark_distance_threshold: float = 100.0  # m
    # a triangulated point whose reprojection error exceeds this in any view is rejected as an outlier
    dynamic_outlier_rejection_threshold: float = 8.0  # px
    # retriangulate when a camera pose moved more than this since the last triangulation
    retriangulation_threshold: float = 1e-5
    rank_tolerance: float = 1.0
    # how a factor learns its track's new observations: "replace" removes the factor and adds a
    # grown copy (removeFactorIndices); "affected-keys" grows it in place and tells iSAM2 through
    # ISAM2UpdateParams.newAffectedKeys, which needs cacheLinearizedFactors off (iSAM2 would reuse
    # the stale linearisation), so every factor in the re-eliminated cliques is relinearised,
    # our Python IMU factors included, which makes it the slower one (benchmarks/bench_optimize.py)
    growth: Literal["affected-keys", "replace"] = "replace"

    def validate(self) -> None:
        if not self.sigma_px > 0:
            raise ValueError("sigma_px", f"must be positive, got {self.sigma_px}")
        if not self.min_parallax_px >= 0:
            raise ValueError("min_parallax_px", f"must be >= 0, got {self.min_parallax_px}")
        if self.max_track_gap < 0:
            raise ValueError("max_track_gap", f"must be >= 0, got {self.max_track_gap}")
        if self.max_track_span < 0:
            raise ValueError("max_track_span", f"must be >= 0, got {self.max_track_span}")
        if self.min_observations < 2:
            raise ValueError("min_observations", f"must be at least 2, got {self.min_observations}")
        for k in ("landmark_distance_threshold", "dynamic_outlier_rejection_threshold", "rank_tolerance"):
            if not getattr(self, k) > 0:
                raise ValueError(k, f"must be positive, got {getattr(self, k)}")


@dataclass(frozen=True)
class Isam2Config:
    # relinearise a variable when its update exceeds this, checked every relinearize_skip updates:
    # checking at every update relinearises much of the trajectory each step (all of it keeps moving
    # slightly), for a few per cent of accuracy (benchmarks/bench_optimize.py)
    relinearize_threshold: float = 0.01
    relinearize_skip: int = 10
    # further isam.update() calls without new factors after each keyframe (the paper used ten
    # iterations in total in Sec. VIII-B)
    extra_iterations: int = 0
    # QR: with a real IMU's tiny noise densities and bias walks the information spans many orders of
    # magnitude, and Cholesky (which squares the condition number) finds an indeterminate system
    # where QR does not. CHOLESKY with HESSIAN vision factors is an option for well-conditioned
    # (simulated) problems.
    factorization: Literal["CHOLESKY", "QR"] = "QR"
    # back-substitution stops at cliques whose solution changed less than this (Gauss-Newton
    # wildfire): without it, reading the newest state re-solves the whole trajectory each step
    wildfire_threshold: float = 0.01
    # only check the top of the Bayes tree for variables to relinearise: it bounds the updates that
    # check (every relinearize_skip-th) at the same accuracy, but the other updates then grow along
    # the trajectory (benchmarks/bench_optimize.py measures both)
    partial_relinearization_check: bool = False

    def validate(self) -> None:
        if not self.wildfire_threshold >= 0:
            raise ValueError("wildfire_threshold", "must be >= 0")
        if not self.relinearize_threshold >= 0:
            raise ValueError("relinearize_threshold", "must be >= 0")
        if self.relinearize_skip < 1:
            raise ValueError("relinearize_skip", "must be >= 1")
        if self.extra_iterations < 0:
            raise ValueError("extra_iterations", "must be >= 0")


@dataclass(frozen=True)
class BatchConfig:
    """Levenberg-Marquardt over the whole graph. While the keyframes are added, the graph is
    re-solved every `reoptimize_every` keyframes (warm-started) so that new keyframes start from
    a good prediction, and once more at the end. Every keyframe (1) is the paper's Fig. 6 batch
    curve; on EuRoC V1_02 with the real IMU, 5 or 10 keyframes of dead reckoning already start LM
    outside its basin (it stalls at the prediction), 2 does not."""

    max_iterations: int = 100
    relative_error_tol: float = 1e-6
    reoptimize_every: int = 1

    def validate(self) -> None:
        if self.max_iterations < 1 or self.reoptimize_every < 1:
            raise ValueError("max_iterations", "max_iterations and reoptimize_every must be >= 1")


@dataclass(frozen=True)
class FixedLagConfig:
    """solver = fixed-lag: gtsam.IncrementalFixedLagSmoother (iSAM2 inside, with the isam2 section's
    parameters) keeps only the keyframes of the last `lag_s` seconds and marginalises the older
    ones into a prior on the window. Each update costs O(window), not O(trajectory)."""

    # s; keyframes older than (newest - lag_s) are marginalised. Keep it above the longest feature
    # gap: a window of IMU factors only passes no vision information on, and the estimate drifts off
    lag_s: float = 5.0

    def validate(self) -> None:
        if not self.lag_s > 0:
            raise ValueError("lag_s", f"must be positive (seconds), got {self.lag_s}")


@dataclass(frozen=True)
class OutputConfig:
    # covariance.csv always holds each keyframe's marginal when it was the newest (with
    # trajectory_newest.tum, the estimate it belongs to); this adds the final smoothed marginals
    # as covariance_smoothed.csv, which belongs to trajectory.tum
    smoothed_covariance: bool = True


@dataclass(frozen=True)
class LimitsConfig:
    """Estimates beyond these are a numerical failure (exit 3), not a result."""

    max_gyro_bias: float = 0.5  # rad/s
    max_acc_bias: float = 2.0  # m/s^2
    max_speed: float = 50.0  # m/s

    def validate(self) -> None:
        for k, v in self.__dict__.items():
            if not v > 0:
                raise ValueError(k, f"must be positive, got {v}")


@dataclass(frozen=True)
class OptimizeConfig:
    # a module of vio_cli.backend.solvers: isam2 (full smoothing), batch (Levenberg-Marquardt),
    # fixed-lag (iSAM2 over a sliding window)
    solver: str = "isam2"
    # "ours": gtsam.CustomFactor on vio_cli.imu.factor_math (eq. 45, App. C) from the .npz;
    # "gtsam": GTSAM's native ImuFactor integrated from the dataset's raw samples
    imu_factor: ImuFactorKind = "ours"
    init: InitSource = "groundtruth"
    # GTSAM ImuFactor only: covariance of the position integration (small: our model has none)
    integration_sigma: float = 1e-4
    prior: PriorConfig = field(default_factory=PriorConfig)
    vision: VisionConfig = field(default_factory=VisionConfig)
    isam2: Isam2Config = field(default_factory=Isam2Config)
    batch: BatchConfig = field(default_factory=BatchConfig)
    fixed_lag: FixedLagConfig = field(default_factory=FixedLagConfig)
    static_init: StaticInitConfig = field(default_factory=StaticInitConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def validate(self) -> None:
        if self.solver not in solver_names():
            raise ValueError("solver", f"must be one of {', '.join(solver_names())}; got {self.solver!r}")
        if not self.integration_sigma > 0:
            raise ValueError("integration_sigma", f"must be positive, got {self.integration_sigma}")
        if self.solver == "fixed-lag" and self.vision.growth == "affected-keys":
            # IncrementalFixedLagSmoother.update takes no ISAM2UpdateParams.newAffectedKeys
            raise ValueError("vision.growth", "solver fixed-lag needs vision.growth = replace "
                                              "(IncrementalFixedLagSmoother cannot announce affected keys)")
        if self.solver == "fixed-lag" and self.vision.max_track_span > 0:
            # a local map re-links factors to keyframes the window has marginalised already: the window
            # loses its vision information and drifts
            raise ValueError("vision.max_track_span", "must be 0 with solver fixed-lag (a local map needs "
                                                      "the whole trajectory: use isam2)")
