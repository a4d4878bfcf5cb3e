"""The back end's configuration (configs/optimize.yaml is generated from it: `make configs`).

The fixed parameters nobody changes are constants beside their code: the prior and no-motion sigmas and
the smart factors' triangulation (backend/factors.py), the still test (graph.py), the solvers' iteration
limits (solvers/), the health test's limits (health.py), the visual-inertial initialiser's thresholds
(init/visual_inertial/).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from vio_cli.backend.init import init_names
from vio_cli.backend.solvers import solver_names
from vio_cli.config import bounded, positive, setting
from vio_cli.imu.config import StaticInitConfig  # the still-period detection, shared with the front end

ImuFactorKind = Literal["ours", "gtsam"]
# what --init accepts: the modules of backend.init (auto: static on a still start, else visual-inertial;
# never the ground truth)
InitRequest = Literal[init_names()]


@dataclass(frozen=True)
class PriorConfig:
    """The prior on the first state (eq. 25) beyond what the initialiser estimates."""

    bias_acc_sigma: float = positive(0.1, 100, 'm/s^2', doc="zero-mean prior on the accelerometer bias: over "
                                                            "seconds it trades against a tilt of gravity")


@dataclass(frozen=True)
class VisualInertialInitConfig:
    """--init visual-inertial: a window of keyframes is accepted once its motion determines the state."""

    min_parallax_px: float = positive(20.0, 10_000, 'px', doc="median rotation-free parallax the SfM's reference "
                                                              "pair needs (none in pure rotation, hover)")
    max_scale_sigma: float = setting(0.1, "relative sigma of the linear alignment's scale above which it waits")
    refine_max_scale_sigma: float = setting(0.3, "... and of the refined window's scale (its joint marginal)")

    def validate(self) -> None:
        for k in ("max_scale_sigma", "refine_max_scale_sigma"):
            if not getattr(self, k) > 0:
                raise ValueError(k, f"must be positive, got {getattr(self, k)}")


@dataclass(frozen=True)
class VisionConfig:
    """Structureless vision factors (Sec. VII, App. D): GTSAM SmartProjectionPoseFactorCal3_S2."""

    sigma_px: float = positive(1.0, 1000, 'px', doc="pixel noise of the observations")
    # the two are the same cost (eq. 55 and App. D's eq. 83). With CHOLESKY, HESSIAN's median update is lower
    # by about a quarter at the same ATE to the digit (benchmarks/bench_online.py --quick --variant
    # jacobian:vision.linearization_mode=JACOBIAN_SVD; docs/results.md): GTSAM forms the Schur complement
    # directly, where a null-space factor is multiplied out into one. JACOBIAN_SVD keeps the Jacobian form
    # QR needs; where CHOLESKY meets an indeterminate system and iSAM2 goes on with QR, the factors are made
    # again in it
    linearization_mode: Literal["HESSIAN", "JACOBIAN_SVD"] = setting(
        "HESSIAN", "HESSIAN: Schur complement on the point (eq. 55); JACOBIAN_SVD: null-space projection (eq. 83)")
    # re-observing a landmark a lap later is a loop closure, which makes every iSAM2 update re-eliminate
    # the trajectory in between (update time growing with the trajectory)
    max_track_gap: int = setting(5, "keyframes; an observation this long after its track's last starts a new "
                                    "factor (a re-detection); 0: never split")
    # each update then re-eliminates at most this many keyframes, so update time stays flat however long
    # features are tracked (benchmarks/bench_online.py); not with the fixed-lag solver (its window does it)
    max_track_span: int = setting(25, "keyframes; a factor keeps the observations of the last this many only; "
                                      "0: all")
    # the splits above bound the cost of each online update; the final estimate is solved once, over the
    # whole graph, so it can afford the loops that a landmark seen again closes (a simulator's ids and
    # a front end that re-identifies landmarks give them; vio track's KLT ids never return, so its tracks
    # are not changed by this). On the simulated streams of benchmarks/bench_vs_gtsam.py the final ATE
    # of the V1_02 runs drops about 4x (0.165 -> 0.04 %); docs/results.md
    rejoin_at_end: bool = setting(True, "the final estimate (solver isam2): a feature seen again under its id "
                                        "after a gap gets one factor of all its observations (a loop), where "
                                        "it triangulates")
    # while the vehicle stands still (vibrating), near-zero baselines triangulate to valid but wildly
    # uncertain points whose Schur complements make the system numerically indefinite
    min_parallax_px: float = bounded(5.0, 0, 10_000, unit='px', doc="a track adds its factor once an observation "
                                                                    "is this far from its first; 0: no gate")
    min_baseline_m: float = bounded(0.02, 0, 1000, unit='m', doc="... and the estimated camera centres of its "
                                                                 "first and newest are this far apart; 0: no gate")
    # the visual-inertial initialiser's refinement turns it off (-1) for its window
    dynamic_outlier_rejection_threshold: float = positive(8.0, 10_000, 'px',
                                                          doc="a triangulated point with a larger reprojection "
                                                              "error in any view is rejected as an outlier")
    # affected-keys needs cacheLinearizedFactors off, so every factor in the re-eliminated cliques is
    # relinearised, our Python IMU factors included: the slower one (benchmarks/bench_optimize.py)
    growth: Literal["affected-keys", "replace"] = setting(
        "replace", "a track's new observation: replace its factor by a grown copy, or grow it in place "
                   "(ISAM2UpdateParams.newAffectedKeys)")

    def validate(self) -> None:
        if self.max_track_gap < 0:
            raise ValueError("max_track_gap", f"must be >= 0, got {self.max_track_gap}")
        if self.max_track_span < 0:
            raise ValueError("max_track_span", f"must be >= 0, got {self.max_track_span}")


@dataclass(frozen=True)
class NoMotionConfig:
    """Zero-velocity and no-motion factors where the platform stands still (as Kimera-VIO's priors).

    Keyframe i is still when the features tracked from keyframe i-1 barely moved, the interval's
    preintegrated rotation is small (backend.graph) and the estimated speed at most max_speed. It then
    gets a prior V(i) = 0 and a between factor X(i-1) = X(i). Without them a still start is dead
    reckoning on the IMU alone (no vision factor passes the parallax gates) and drifts by metres on a
    real IMU within seconds."""

    enabled: bool = setting(True, "add the factors at still keyframes")
    # far features move less than the pixel threshold at a slow walk (0.3 m/s at 8 m: 2.1 px per 0.2 s),
    # and a 1 mm no-motion prior there throws the estimate off
    max_speed: float = positive(0.05, 100, 'm/s', doc="still only if the estimated and the IMU-predicted "
                                                      "speeds are at most this")


@dataclass(frozen=True)
class RelinearizeThresholds:
    """Relinearise a variable when a component of its update exceeds its type's threshold.

    GTSAM ISAM2ThresholdMap, per type because the factors are not equally nonlinear in each: the IMU
    factor is linear in velocity and (to first order, eq. 44) in the biases, and both it and the vision
    factors depend on position far more weakly than on rotation. A single 0.01 for everything made
    every 10th update relinearise almost the whole trajectory (benchmarks/bench_realistic.py)."""

    rotation: float = setting(0.01, "the factors are most nonlinear in rotation", unit="rad")
    position: float = setting(0.05, "tighter relinearises most of the trajectory each time it checks", unit="m")
    velocity: float = setting(0.05, "the IMU factor is linear in velocity", unit="m/s")
    bias_acc: float = setting(0.05, "... and, to first order (eq. 44), in the biases", unit="m/s^2")
    bias_gyro: float = setting(0.01, "the gyro bias rotates the preintegrated rotation", unit="rad/s")

    def validate(self) -> None:
        for k, v in self.__dict__.items():
            if not v >= 0:
                raise ValueError(k, f"must be >= 0, got {v}")

    def vectors(self) -> dict[str, tuple[float, ...]]:
        """Per symbol character (X pose [rotation, position], V velocity, B bias [acc, gyro])."""
        return {"x": (self.rotation,) * 3 + (self.position,) * 3, "v": (self.velocity,) * 3,
                "b": (self.bias_acc,) * 3 + (self.bias_gyro,) * 3}


@dataclass(frozen=True)
class Isam2Config:
    """iSAM2, one update per keyframe (solver isam2, and inside the fixed-lag smoother)."""

    relinearize_threshold: RelinearizeThresholds = field(default_factory=RelinearizeThresholds)
    # checking at every update relinearises much of the trajectory each step (all of it keeps moving
    # slightly), for a few per cent of accuracy (benchmarks/bench_optimize.py)
    relinearize_skip: int = bounded(10, 1, 100_000, doc="check for relinearisation every this many updates")
    # otherwise the new keyframe's factors stay linearised at its prediction for up to relinearize_skip
    # updates, and the real-time estimate is one Gauss-Newton step from there (benchmarks/bench_online.py)
    relinearize_when_moved: bool = setting(True, "... and after an update that moved the new keyframe beyond "
                                                 "a threshold, or of the first 3 s (the initial state settling)")
    # relinearising a keyframe makes iSAM2 re-eliminate every clique from it to the root, i.e. all
    # keyframes since, so a window bounds the work of every update; the final estimate relinearises all
    relinearize_window_s: float = bounded(5.0, 0, 1e6, unit='s', doc="relinearise the keyframes of the last this "
                                                                     "many seconds only; 0: all")
    # with a real IMU's tiny noise densities the information spans many orders of magnitude, and
    # Cholesky (which squares the condition number) can meet an indeterminate system where QR does not:
    # then iSAM2 is rebuilt with QR at that keyframe and goes on with it (run.yaml says where)
    factorization: Literal["CHOLESKY", "QR"] = setting("CHOLESKY", "CHOLESKY (2-2.5x faster) or QR (robust; needs "
                                                                   "vision.linearization_mode JACOBIAN_SVD)")
    # it bounds the updates that check at the same accuracy, but the other updates then grow along the
    # trajectory (benchmarks/bench_optimize.py measures both)
    partial_relinearization_check: bool = setting(False, "check only the top of the Bayes tree for variables "
                                                         "to relinearise")
    # the thresholds and window above leave old keyframes linearised up to a few cm off; the marginals
    # are those of the last step's linearisation point. The real-time view (trajectory_newest.tum,
    # covariance.csv) is unchanged
    # (one step: a second moved the final ATE by less than 0.001 % of the path on the real-motion streams of
    # benchmarks/bench_online.py and costs as much as a sixth of the updates)
    final_relinearizations: int = setting(1, "Gauss-Newton steps over the whole graph, all relinearised, before "
                                             "the final estimate")

    def validate(self) -> None:
        try:
            self.relinearize_threshold.validate()
        except ValueError as exc:
            raise ValueError(f"relinearize_threshold.{exc.args[0]}", exc.args[1]) from None
        if self.final_relinearizations < 0:
            raise ValueError("final_relinearizations", "must be >= 0")


@dataclass(frozen=True)
class FixedLagConfig:
    """solver fixed-lag: iSAM2 over a sliding window, older keyframes marginalised into a prior.

    gtsam.IncrementalFixedLagSmoother, with the isam2 section's parameters but tighter relinearisation
    thresholds (solvers/fixed_lag.py). Each update costs O(window), not O(trajectory)."""

    # a window of IMU factors only passes no vision information on, and the estimate drifts off
    lag_s: float = positive(5.0, 100_000, 's', doc="keyframes older than newest - lag_s are marginalised; keep "
                                                   "it above the longest feature gap")


@dataclass(frozen=True)
class HealthConfig:
    """The per-update consistency test and its repair (backend.health).

    A failed test drops the offending no-motion factors and relinearises the whole graph
    (Levenberg-Marquardt from the current estimate, then a fresh iSAM2 at its result); a final estimate
    that still fails exits 3."""

    enabled: bool = setting(True, "test each update (and the final estimate), repair a failed one")


@dataclass(frozen=True)
class OutputConfig:
    """Optional outputs of `vio optimize`."""

    # covariance.csv always holds each keyframe's marginal when it was the newest (with
    # trajectory_newest.tum, the estimate it belongs to)
    smoothed_covariance: bool = setting(True, "also write covariance_smoothed.csv: the final smoothed marginals "
                                              "(of trajectory.tum)")


@dataclass(frozen=True)
class LimitsConfig:
    """Estimates beyond these are a numerical failure (exit 3), not a result."""

    max_gyro_bias: float = positive(0.5, 100, 'rad/s', doc="largest gyro bias estimate")
    max_acc_bias: float = positive(2.0, 1000, 'm/s^2', doc="largest accelerometer bias estimate")


@dataclass(frozen=True)
class OptimizeConfig:
    """`vio optimize`: the back end (factor graph, solver, first state, checks)."""

    solver: str = setting("isam2", "a module of vio_cli/backend/solvers/: isam2 (full smoothing), batch "
                                   "(Levenberg-Marquardt) or fixed-lag")
    imu_factor: ImuFactorKind = setting("ours", "ours: eq. 45 from the .npz (CustomFactor); gtsam: GTSAM's "
                                                "ImuFactor from the raw samples")
    init: InitRequest = setting("auto", "first state: auto (static on a still start, else visual-inertial), "
                                        "or one forced; groundtruth for studies")
    imu_only: bool = setting(False, "accept tracks that make no vision factor (an IMU-only estimate)")
    prior: PriorConfig = field(default_factory=PriorConfig)
    vision: VisionConfig = field(default_factory=VisionConfig)
    no_motion: NoMotionConfig = field(default_factory=NoMotionConfig)
    isam2: Isam2Config = field(default_factory=Isam2Config)
    fixed_lag: FixedLagConfig = field(default_factory=FixedLagConfig)
    static_init: StaticInitConfig = field(default_factory=StaticInitConfig)
    vi_init: VisualInertialInitConfig = field(default_factory=VisualInertialInitConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    health: HealthConfig = field(default_factory=HealthConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def validate(self) -> None:
        if self.solver not in solver_names():
            raise ValueError("solver", f"must be one of {', '.join(solver_names())}; got {self.solver!r}")
        if self.vision.linearization_mode == "HESSIAN" and self.isam2.factorization == "QR":
            # QR eliminates Jacobian factors: a Hessian one is converted by a Cholesky of its information,
            # and a smart factor's Schur complement is singular (rank 2m - 3 over 6m pose dimensions)
            raise ValueError("vision.linearization_mode", "HESSIAN needs isam2.factorization = CHOLESKY (QR "
                                                          "cannot factor a singular Schur complement); use "
                                                          "JACOBIAN_SVD with QR")
        if self.solver == "fixed-lag" and self.vision.growth == "affected-keys":
            # IncrementalFixedLagSmoother.update takes no ISAM2UpdateParams.newAffectedKeys
            raise ValueError("vision.growth", "solver fixed-lag needs vision.growth = replace "
                                              "(IncrementalFixedLagSmoother cannot announce affected keys)")
