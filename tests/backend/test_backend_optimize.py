"""`optimize` on the paper's simulated scenario (vio simulate's library API, short runs): accuracy
of iSAM2 and batch LM, --imu-factor gtsam vs ours, outliers, a feature gap, numerical failures.

The full 120 m study (seeds 0-4) is `vio paper fig7 --runs 5`; the bounds here are set from
measured values on 30 s runs (see each test)."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import gtsam
import numpy as np
import pytest

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.errors import BackendError
from vio_cli.backend.factors import make_bias
from vio_cli.backend.graph import GraphBuilder, KeyframeState
from vio_cli.backend.optimize import optimize
from vio_cli.backend.solvers.batch import REOPTIMIZE_EVERY
from vio_cli.config import load_config
from vio_cli.data import Tracks
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import accuracy, problem_from_simulation, realtime_accuracy

LOCAL_MAP_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "optimize_local_map.yaml"


def simulated_problem(duration_s: float, seed: int = 0):
    """The paper's scenario cut to `duration_s` (vio simulate's library API)."""
    cfg = SimulationConfig()
    ds = simulate_dataset(replace(cfg, trajectory=replace(cfg.trajectory, max_duration_s=duration_s)), seed)
    return problem_from_simulation(ds), ds


def ate(res, ds) -> dict:
    return accuracy(res, ds)


def ate_newest(res, ds) -> float:
    return realtime_accuracy(res, ds)["trans_rmse_m"]


def final_bias_errors(res, ds):
    a = accuracy(res, ds)
    return a["bias_gyro_error"], a["bias_acc_error"]


@pytest.fixture(scope="module")
def run30():
    problem, ds = simulated_problem(30.0, seed=0)
    return problem, ds, optimize(problem, OptimizeConfig())


def test_isam2_accuracy_on_short_paper_scenario(run30):
    """30 s (30 m, 75 keyframes), seed 0. Measured: ATE 0.096 m (0.32 % of the distance), rotation
    0.22 deg, final bias errors 7.5e-4 rad/s and 2.9e-2 m/s^2. Bounds ~1.4x or more."""
    problem, ds, res = run30
    e = ate(res, ds)
    bg_err, ba_err = final_bias_errors(res, ds)
    assert len(res.t_ns) == len(ds.keyframe_t_ns)
    assert e["trans_rmse_m"] < 0.135
    assert e["rot_rmse_deg"] < 0.4
    assert bg_err < 2e-3
    assert ba_err < 0.05
    assert res.stats["vision_factors_zeroed"] < 0.05 * res.stats["vision_factors_valid"]
    assert res.health["failed_updates"] == 0 and res.health["final_consistent"]  # never fires on the paper's
    # the marginals are proper covariances and the first pose (fixed by the prior) is the most certain
    eig = np.linalg.eigvalsh(res.pose_cov)
    assert np.all(eig > 0)
    assert np.trace(res.pose_cov[0][3:, 3:]) < np.trace(res.pose_cov[-1][3:, 3:])
    # the 3-sigma bounds of the final position contain the true error (in the body frame)
    j = int(np.searchsorted(ds.groundtruth.t_ns, res.t_ns[-1]))
    err_body = res.R[-1].T @ (ds.groundtruth.p[j] - res.p[-1])
    assert np.all(np.abs(err_body) < 3 * np.sqrt(np.diag(res.pose_cov[-1])[3:]) + 1e-3)


@pytest.mark.slow
def test_isam2_within_ten_percent_of_batch(run30):
    """The refined final estimate (isam2.final_relinearizations, a batch solve of iSAM2's graph) is batch's
    by construction; the incremental one, relinearised as the paper figures do (1 cm in position, no
    window: vio paper fig7), within 10 % (1.37x with the defaults' 5 cm and 5 s window)."""
    problem, ds, _ = run30
    batch = optimize(problem, OptimizeConfig(solver="batch"))
    # the same graph as batch's: without the loops iSAM2's final pass closes (vision.rejoin_at_end)
    res = optimize(problem, load_config(OptimizeConfig, None, ["vision.rejoin_at_end=false"]))
    incremental = optimize(problem, load_config(OptimizeConfig, None, [
        "isam2.final_relinearizations=0", "isam2.relinearize_window_s=0", "isam2.relinearize_threshold.position=0.01",
        "vision.rejoin_at_end=false"]))
    e_isam, e_batch = ate(res, ds)["trans_rmse_m"], ate(batch, ds)["trans_rmse_m"]
    assert abs(e_isam / e_batch - 1) < 0.02
    assert ate(incremental, ds)["trans_rmse_m"] <= 1.10 * e_batch
    assert len(batch.timing_update_ms) >= len(res.t_ns) // REOPTIMIZE_EVERY


def test_gtsam_imu_factor_gives_the_same_keyframes():
    """--imu-factor gtsam (native ImuFactor from the raw samples) vs our CustomFactor: same MAP."""
    problem, ds = simulated_problem(12.0, seed=1)
    ours = optimize(problem, OptimizeConfig())
    theirs = optimize(problem, OptimizeConfig(imu_factor="gtsam"))
    assert np.abs(ours.p - theirs.p).max() < 1e-3


def test_gross_outliers_are_rejected(run30):
    """5 % of the observations replaced by uniformly random pixels: position RMSE grows <= 20 %."""
    problem, ds, res = run30
    rng = np.random.default_rng(7)
    tr = problem.tracks
    bad = rng.random(len(tr)) < 0.05
    w, h = problem.camera.resolution
    uv = tr.uv.copy()
    uv[bad] = rng.uniform([0, 0], [w, h], size=(int(bad.sum()), 2))
    noisy = optimize(replace(problem, tracks=Tracks(tr.t_ns, tr.feature_id, uv)), OptimizeConfig())
    clean_rmse, noisy_rmse = ate(res, ds)["trans_rmse_m"], ate(noisy, ds)["trans_rmse_m"]
    assert noisy_rmse <= 1.2 * clean_rmse + 2e-3


def test_feature_gap_falls_back_on_the_imu(run30):
    """No observation at all for 3 s (7 keyframes): the IMU factors carry the estimate, the vision
    factors resume after the gap, and the trajectory error stays close to the gap-free run."""
    problem, ds, res = run30
    tr = problem.tracks
    t0 = ds.keyframe_t_ns[0]
    keep = ~((tr.t_ns > t0 + 10e9) & (tr.t_ns < t0 + 13e9))
    gap = optimize(replace(problem, tracks=Tracks(tr.t_ns[keep], tr.feature_id[keep], tr.uv[keep])), OptimizeConfig())
    assert len(gap.t_ns) == len(res.t_ns)  # the keyframes in the gap are still estimated
    assert ate(gap, ds)["trans_rmse_m"] < 2.5 * ate(res, ds)["trans_rmse_m"]
    j = np.searchsorted(ds.groundtruth.t_ns, gap.t_ns)
    err = np.linalg.norm(gap.p - ds.groundtruth.p[j], axis=1)
    err_full = np.linalg.norm(res.p - ds.groundtruth.p[j], axis=1)
    in_gap = (gap.t_ns > t0 + 10e9) & (gap.t_ns < t0 + 13e9)
    # measured: 0.158 m in the gap against 0.153 m at the same keyframes without it
    assert err[in_gap].max() < err_full[in_gap].max() + 0.05


def test_runaway_bias_is_a_one_line_error(run30):
    problem, ds, _ = run30
    cfg = load_config(OptimizeConfig, None, ["limits.max_acc_bias=0.01"])  # the simulated bias is ~0.07
    with pytest.raises(BackendError) as err:
        optimize(problem, cfg)
    msg = str(err.value)
    assert msg.startswith("keyframe 0 (t = ") and "accelerometer bias ran away" in msg and "\n" not in msg


def test_nan_measurement_names_keyframe_and_variable(run30):
    problem, ds, _ = run30
    dv = problem.pre.dv.copy()
    dv[5] = np.nan
    with pytest.raises(BackendError) as err:
        optimize(replace(problem, pre=replace(problem.pre, dv=dv)), OptimizeConfig())
    msg = str(err.value)
    assert "keyframe 6" in msg and "\n" not in msg
    assert "NaN" in msg or "indeterminate linear system" in msg


def test_indeterminant_system_names_the_variable(run30):
    """An interval whose IMU covariance is absurdly large inside a feature gap leaves that keyframe's
    pose and velocity unconstrained: CHOLESKY meets GTSAM's IndeterminantLinearSystemException, the
    solver goes on with QR from there, and the keyframes after the break drift off until the limits
    catch them, or a relinearising update meets the unconstrained system again: either way, one line
    naming the keyframe."""
    problem, ds, _ = run30
    tr = problem.tracks
    kt = ds.keyframe_t_ns
    keep = ~((tr.t_ns >= kt[8]) & (tr.t_ns <= kt[12]))
    cov = problem.pre.cov.copy()
    cov[9] *= 1e40
    cov[10] *= 1e40
    broken = replace(problem, pre=replace(problem.pre, cov=cov),
                     tracks=Tracks(tr.t_ns[keep], tr.feature_id[keep], tr.uv[keep]))
    with pytest.raises(BackendError) as err:
        optimize(broken, OptimizeConfig())
    msg = str(err.value)
    assert "\n" not in msg
    assert re.match(r"keyframe (1\d|[2-4]\d) .*: (the (velocity|gyro bias|accelerometer bias) ran away|health check: "
                    r"indeterminate linear system)", msg), msg


def test_gtsams_indeterminant_system_message_names_the_variable():
    from vio_cli.backend.errors import describe_gtsam_error
    from vio_cli.backend.factors import V

    exc = RuntimeError(f"\nIndeterminant linear system detected while working near variable\n{V(11)} (Symbol: v11)."
                       "\n\nThrown when a linear system is ill-posed.")
    msg = describe_gtsam_error(exc, np.arange(20) * 10)
    assert msg == "indeterminate linear system (unconstrained or NaN) near the velocity of keyframe 11 (t = 110 ns)"


@pytest.mark.slow
def test_real_imu_v1_02_with_synthetic_tracks(euroc_v1_02_imu):
    """EuRoC V1_02's real IMU and ground truth, tracks synthesised along it (vio simulate --from).
    Measured (seed 0): defaults (odometry) ATE 0.051 m (seeds 1, 2: 0.047, 0.055); with the local map
    of configs/optimize_local_map.yaml (with QR) 0.021 m (seeds 1, 2: 0.020, 0.021; target < 0.05 m),
    final gyro bias error 3.6e-4 rad/s, accel 1.1e-2 m/s^2 (against the GT biases of the EuRoC
    estimate)."""
    from vio_cli.simulation.dataset import simulate_from_recording

    ds = simulate_from_recording(euroc_v1_02_imu, SimulationConfig(), 0)
    problem = problem_from_simulation(ds)
    real_imu = ["vision.linearization_mode=JACOBIAN_SVD", "isam2.factorization=QR"]  # see the preset's comment
    a = accuracy(optimize(problem, load_config(OptimizeConfig, LOCAL_MAP_CONFIG, real_imu)), ds)
    assert a["trans_rmse_m"] < 0.03
    assert a["bias_gyro_error"] < 7e-4
    assert a["bias_acc_error"] < 0.02
    assert accuracy(optimize(problem, OptimizeConfig()), ds)["trans_rmse_m"] < 0.065


def test_local_map_ties_laps_together(run30):
    """30 s = 1.6 laps of the circle: with configs/optimize_local_map.yaml a landmark seen again a lap
    later rejoins its factor as it comes back, in the online estimate too. Measured: ATE 0.015 m against
    0.094 m for odometry (the defaults without vision.rejoin_at_end; with it, the defaults' final estimate
    closes the laps at the end: 0.018 m); real-time ATE 0.090 against the defaults' 0.144 m."""
    problem, ds, res = run30
    odometry = optimize(problem, load_config(OptimizeConfig, None, ["vision.rejoin_at_end=false"]))
    local = optimize(problem, load_config(OptimizeConfig, LOCAL_MAP_CONFIG))
    assert ate(local, ds)["trans_rmse_m"] < 0.3 * ate(odometry, ds)["trans_rmse_m"]
    assert ate(res, ds)["trans_rmse_m"] < 0.3 * ate(odometry, ds)["trans_rmse_m"]
    assert local.stats["smart_factors"] < odometry.stats["smart_factors"]  # fewer, longer factors
    np.testing.assert_array_equal(res.p_newest, odometry.p_newest)  # the defaults' online estimate: odometry
    assert ate_newest(local, ds) < 0.75 * ate_newest(res, ds)


def test_track_span_bounds_every_factor():
    """vision.max_track_span = S: a factor holds observations of the last S keyframes only (older
    views are dropped as it grows), while a landmark re-observed within S keyframes links to its
    earlier views."""
    problem, ds = simulated_problem(30.0, seed=1)
    span = 45  # keyframes; one lap is 47
    cfg = load_config(OptimizeConfig, None, ["vision.max_track_gap=0", f"vision.max_track_span={span}"])
    builder = GraphBuilder(problem, cfg)
    gt = ds.groundtruth
    widest, removed = 0, 0
    for i in range(builder.num_keyframes):
        j = int(np.searchsorted(gt.t_ns, builder.keyframe_times[i]))
        latest = KeyframeState(gtsam.Pose3(gtsam.Rot3(gt.R[j]), gt.p[j]), gt.v[j], make_bias(gt.bg[j], gt.ba[j]))
        removed += len(builder.keyframe(i, latest).removed_slots)
        for f in builder.vision_factors.values():
            keys = [gtsam.Symbol(k).index() for k in f.keys()]
            assert max(keys) - min(keys) < span
            widest = max(widest, max(keys) - min(keys))
    assert widest > 30 and removed > 0  # laps are linked, and old views were dropped
@pytest.mark.parametrize("growth", ["replace", "affected-keys"])
def test_vision_factors_remade_in_another_form_are_the_same_factors(growth):
    """GraphBuilder.remake_vision_factors (the CHOLESKY -> QR fallback): every vision factor in the graph,
    those of tracks that started afresh after a gap included, is made again in JACOBIAN_SVD form over the
    same views, with the same error (eq. 55 and eq. 83 are one cost), and the tracks hold the copies."""
    problem, ds = simulated_problem(20.0, seed=1)
    cfg = load_config(OptimizeConfig, None, [f"vision.growth={growth}", "vision.max_track_gap=1"])
    builder = GraphBuilder(problem, cfg)
    gt, values = ds.groundtruth, gtsam.Values()
    for i in range(builder.num_keyframes):
        j = int(np.searchsorted(gt.t_ns, builder.keyframe_times[i]))
        values.insert(gtsam.Symbol("x", i).key(), gtsam.Pose3(gtsam.Rot3(gt.R[j]), gt.p[j]))
        latest = KeyframeState(gtsam.Pose3(gtsam.Rot3(gt.R[j]), gt.p[j]), gt.v[j], make_bias(gt.bg[j], gt.ba[j]))
        builder.keyframe(i, latest)
    old = dict(builder.vision_factors)
    orphans = set(old) - {id(tr.factor) for tr in builder.tracks.values() if tr.factor is not None}
    assert cfg.vision.linearization_mode == "HESSIAN" and len(old) > 100 and orphans  # (gaps left factors behind)
    copies = builder.remake_vision_factors("JACOBIAN_SVD")
    assert set(copies) == set(old) and builder.cfg.vision.linearization_mode == "JACOBIAN_SVD"
    for key, factor in old.items():
        copy = copies[key]
        assert list(copy.keys()) == list(factor.keys())
        assert copy.error(values) == pytest.approx(factor.error(values), rel=1e-9, abs=1e-12)
    assert {id(f) for f in builder.vision_factors.values()} == {id(f) for f in copies.values()}
    assert all(id(tr.factor) in builder.vision_factors for tr in builder.tracks.values() if tr.factor is not None)


def test_growing_factors_in_place_equals_replacing_them(run30):
    """vision.growth = affected-keys (ISAM2UpdateParams.newAffectedKeys on the factor's slot) and
    replace (removeFactorIndices + a grown copy) describe the same graph: same estimate."""
    problem, ds, res = run30
    grown = optimize(problem, load_config(OptimizeConfig, None, ["vision.growth=affected-keys"]))
    assert grown.stats["smart_factors"] == res.stats["smart_factors"]
    assert np.abs(grown.p - res.p).max() < 1e-3
    # and the HESSIAN (Schur complement, eq. 55) form of the defaults matches the null-space (App. D, eq. 83)
    # form, with Cholesky and with QR
    for factorization in ("CHOLESKY", "QR"):
        null_space = optimize(problem, load_config(OptimizeConfig, None, ["vision.linearization_mode=JACOBIAN_SVD",
                                                                          f"isam2.factorization={factorization}"]))
        assert np.abs(null_space.p - res.p).max() < 1e-3
