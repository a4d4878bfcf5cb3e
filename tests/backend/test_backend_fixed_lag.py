"""`optimize --solver fixed-lag` (gtsam.IncrementalFixedLagSmoother, vio_cli.backend.fixed_lag) on
the paper's simulated scenario cut to 40 s (100 keyframes, 41 m), with a 3 s lag (8 keyframes):
it runs past the lag without marginalisation errors, stays close to full iSAM2, keeps the window
bounded, and its covariances mean what OptimizeResult says; plus the CLI options and their errors.

The 120 m figures and the update-time comparison are benchmarks/bench_fixed_lag.py."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from support import write_optimize_inputs

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.optimize import optimize
from vio_cli.cli.main import cli
from vio_cli.config import ConfigError, load_config
from vio_cli.data import Tracks
from vio_cli.io.euroc import read_groundtruth_csv
from vio_cli.io.optimize_outputs import OUTPUT_FILES, SMOOTHED_COVARIANCE_FILE
from vio_cli.io.tracks import read_tracks
from vio_cli.io.tum import read_tum
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import accuracy, problem_from_simulation

LAG_S = 3.0
KEYFRAME_RATE_HZ = 2.5  # the scenario's (configs/simulation.yaml camera.keyframe_rate_hz)


def fixed_lag_config(*sets: str) -> OptimizeConfig:
    return load_config(OptimizeConfig, None, ["solver=fixed-lag", f"fixed_lag.lag_s={LAG_S}", *sets])


def position_trace(cov: np.ndarray) -> np.ndarray:
    return np.trace(cov[:, 3:, 3:], axis1=1, axis2=2)


@pytest.fixture(scope="module")
def sim40():
    ds = simulate_dataset(load_config(SimulationConfig, None, ["trajectory.max_duration_s=40"]), 0)
    problem = problem_from_simulation(ds)
    # full iSAM2 with the same information: without the loops its final estimate closes where the
    # simulator's landmarks come back (vision.rejoin_at_end), which a fixed lag cannot reach
    return problem, ds, optimize(problem, load_config(OptimizeConfig, None, ["vision.rejoin_at_end=false"]))


@pytest.fixture(scope="module")
def fixed40(sim40):
    problem, ds, _ = sim40
    return optimize(problem, fixed_lag_config())


def test_runs_far_past_the_lag_with_a_bounded_window(sim40, fixed40):
    problem, ds, full = sim40
    res = fixed40
    n = len(ds.keyframe_t_ns)
    duration = (ds.keyframe_t_ns[-1] - ds.keyframe_t_ns[0]) * 1e-9
    assert duration > 10 * LAG_S and n == 100
    np.testing.assert_array_equal(res.t_ns, ds.keyframe_t_ns)
    for a in (res.R, res.p, res.v, res.bias_gyro, res.bias_acc, res.pose_cov, res.pose_cov_newest):
        assert np.all(np.isfinite(a))
    assert len(res.timing_update_ms) == n and np.all(res.timing_update_ms > 0)
    # the smoother holds the keyframes of the last LAG_S seconds only: 3 variables (X, V, B) each
    window = res.stats["window_variables"]
    max_keyframes = int(np.floor(LAG_S * KEYFRAME_RATE_HZ)) + 1
    assert window.max() == 3 * max_keyframes == 24
    assert np.all(window[max_keyframes:] == window.max())  # full from then on, never growing
    assert res.stats["window_keyframes_final"] == max_keyframes
    # the number of factors stays bounded too (full iSAM2 reaches ~900 here)
    assert res.timing_num_factors[-50:].max() < 1.5 * res.timing_num_factors[20:50].max()
    assert full.timing_num_factors[-1] > 5 * res.timing_num_factors[-1]
    assert res.stats["vision_factors_valid"] > 0 and res.stats["vision_factors_zeroed"] <= 2


def test_accuracy_close_to_full_isam2(sim40, fixed40):
    """Measured (seed 0, 40 s): fixed-lag 3 s ATE 0.173 m (0.43 % of 41 m), full iSAM2 0.099 m,
    ratio 1.75; rotation 0.37 deg. Bound: 2.5x iSAM2."""
    _, ds, full = sim40
    a, ref = accuracy(fixed40, ds), accuracy(full, ds)
    assert a["trans_rmse_m"] <= 2.5 * ref["trans_rmse_m"]
    assert a["trans_rmse_m"] < 0.25 and a["rot_rmse_deg"] < 0.6
    assert a["bias_gyro_error"] < 4e-3 and a["bias_acc_error"] < 0.1


def test_feature_gap_shorter_than_the_lag_falls_back_on_the_imu(sim40):
    """No observation for 2.5 s (6 keyframes) inside the 3 s window. Measured: ATE 0.138 m (full
    iSAM2 on the same gap 0.089 m), largest error in the gap 0.19 m, over the last 10 keyframes
    0.28 m. (A gap longer than the lag leaves a window of IMU factors only, whose marginal holds no
    vision information: measured divergence, 3.4 m with a 5 s gap -- keep the lag above the
    longest expected gap.)"""
    problem, ds, _ = sim40
    tr = problem.tracks
    t0 = ds.keyframe_t_ns[0]
    keep = ~((tr.t_ns > t0 + 10e9) & (tr.t_ns < t0 + 12.5e9))
    res = optimize(replace(problem, tracks=Tracks(tr.t_ns[keep], tr.feature_id[keep], tr.uv[keep])),
                   fixed_lag_config())
    assert len(res.t_ns) == len(ds.keyframe_t_ns)
    err = np.linalg.norm(res.p - ds.groundtruth.p[np.searchsorted(ds.groundtruth.t_ns, res.t_ns)], axis=1)
    in_gap = (res.t_ns > t0 + 10e9) & (res.t_ns < t0 + 12.5e9)
    assert in_gap.sum() == 6
    assert accuracy(res, ds)["trans_rmse_m"] < 0.2
    assert err[in_gap].max() < 0.3 and err[-10:].max() < 0.4


def test_lag_longer_than_the_run_is_full_isam2(sim40):
    """Nothing is ever marginalised: the same updates as full iSAM2 with the same relinearisation
    (thresholds, no window, no final relinearisation, none after a moved update) and the same vision
    factors (fixed-lag keeps no track span, and closes no loop at the end), so the same estimate and final
    marginals."""
    problem, ds, _ = sim40
    same = [f"isam2.relinearize_threshold.{k}=0.01" for k in ("position", "velocity", "bias_acc")]
    full = optimize(problem, load_config(OptimizeConfig, None, [*same, "isam2.relinearize_window_s=0",
                                                                "isam2.final_relinearizations=0",
                                                                "isam2.relinearize_when_moved=false",
                                                                "vision.max_track_span=0",
                                                                "vision.rejoin_at_end=false"]))
    res = optimize(problem, load_config(OptimizeConfig, None, ["solver=fixed-lag", "fixed_lag.lag_s=100"]))
    np.testing.assert_allclose(res.p, full.p, atol=1e-9)
    np.testing.assert_allclose(res.pose_cov, full.pose_cov, rtol=1e-9, atol=1e-15)
    assert res.stats["window_variables"][-1] == 3 * len(ds.keyframe_t_ns)


def test_covariances_newest_and_at_leaving(sim40, fixed40):
    """pose_cov_newest[i]: the marginal right after update i, filtering only (no later keyframes):
    not smaller than full iSAM2's smoothed marginal, but for linearisation: full iSAM2's final marginals
    are at its final (relinearised) estimate, up to 7 % larger at the end of this run, where no
    later keyframe adds to them (measured ratio of position traces >= 0.94).
    pose_cov[i]: at the last update keyframe i was in the window; the window's later keyframes
    only add information (marginalise mode keeps it all): never larger than pose_cov_newest[i]
    (measured ratio 0.25 .. 1.0, median 0.95)."""
    _, _, full = sim40
    res = fixed40
    newest, leaving = position_trace(res.pose_cov_newest), position_trace(res.pose_cov)
    assert np.all(newest >= 0.9 * position_trace(full.pose_cov))
    assert np.all(leaving <= 1.001 * newest)
    ratio = leaving[1:-8] / newest[1:-8]  # the marginalised keyframes (the first is held by its prior)
    assert ratio.min() < 0.5 and np.median(ratio) < 0.99  # measured 0.25 and 0.95
    # the newest keyframe's marginal equals the final one: nothing came after it
    np.testing.assert_allclose(res.pose_cov[-1], res.pose_cov_newest[-1], rtol=1e-6, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(res.pose_cov) > 0) and np.all(np.linalg.eigvalsh(res.pose_cov_newest) > 0)
    # covariance time is measured apart from the update time
    assert len(res.stats["covariance_ms"]) == len(res.timing_update_ms)
    # the first pose, fixed by the prior (sigma 1e-3 m), keeps its prior-sized position marginal
    assert np.sqrt(leaving[0] / 3) < 1.1e-3


def test_real_imu_v1_02_with_synthetic_tracks(euroc_v1_02_imu):
    """EuRoC V1_02's real IMU and ground truth, tracks synthesised along it (vio simulate --from),
    5 s lag. The vehicle stands still for ~4 s: with the default parallax gate (5 px) no vision
    factor exists then, the real-time estimate dead-reckons metres away before take-off (full
    iSAM2's does too; its later smoothing repairs the past, a fixed-lag window cannot: measured
    divergence). Without the gate the window stays anchored. Measured: ATE 0.036 m (0.055 m checking
    relinearisation at every update; full iSAM2, default setting: 0.051 m), final bias errors
    5e-4 rad/s and 9e-3 m/s^2."""
    from vio_cli.simulation.dataset import simulate_from_recording

    ds = simulate_from_recording(euroc_v1_02_imu, SimulationConfig(), 0)
    res = optimize(problem_from_simulation(ds), fixed_lag_config("fixed_lag.lag_s=5", "vision.min_parallax_px=0"))
    a = accuracy(res, ds)
    assert a["trans_rmse_m"] < 0.05
    assert a["bias_gyro_error"] < 1e-3 and a["bias_acc_error"] < 0.02


def test_fixed_lag_rejects_growing_factors_in_place():
    with pytest.raises(ConfigError, match="vision.growth"):
        load_config(OptimizeConfig, None, ["solver=fixed-lag", "vision.growth=affected-keys"])


@pytest.fixture(scope="module")
def sim_folder(tmp_path_factory):
    """A 12 s simulated dataset (paper scenario) on disk and its preintegrated intervals."""
    return write_optimize_inputs(tmp_path_factory.mktemp("sim"), 12.0, 2)


def run(*args):
    init = [] if "--init" in args else ["--init", "groundtruth"]  # the solver is under test, not the start
    return CliRunner().invoke(cli, ["optimize", *map(str, args), *init])


def test_cli_fixed_lag_writes_every_output(sim_folder, tmp_path):
    data, pre, tracks, ds = sim_folder
    out = tmp_path / "out"
    r = run(data, "--preintegrated", pre, "--tracks", tracks, "-o", out, "--solver", "fixed-lag", "--lag", "3")
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES + (SMOOTHED_COVARIANCE_FILE,))
    kt = read_tracks(tracks).keyframe_times_ns
    tum = read_tum(out / "trajectory.tum")
    np.testing.assert_allclose(tum.t_s, kt * 1e-9, atol=1e-6)
    states = read_groundtruth_csv(out / "states.csv")
    j = np.searchsorted(ds.groundtruth.t_ns, kt)
    assert np.abs(states.p - ds.groundtruth.p[j]).max() < 0.15  # 12 m of flight; measured 0.05 m
    for name in ("covariance.csv", SMOOTHED_COVARIANCE_FILE):  # when newest / when it left the window
        cov = np.loadtxt(out / name, delimiter=",", comments="#")
        assert cov.shape == (len(kt), 37) and np.all(np.isfinite(cov))
    newest = read_tum(out / "trajectory_newest.tum")
    assert np.abs(newest.p - ds.groundtruth.p[j]).max() < 0.15
    timing = [line for line in (out / "timing.csv").read_text().splitlines() if not line.startswith("#")]
    assert len(timing) == len(kt) + 1
    info = yaml.safe_load((out / "run.yaml").read_text())
    assert info["config"]["solver"] == "fixed-lag" and info["config"]["fixed_lag"]["lag_s"] == 3.0
    assert "fixed-lag" in r.output


@pytest.mark.parametrize("lag", ["0", "-1.5"])
def test_cli_bad_lag_is_a_config_error(sim_folder, tmp_path, lag):
    data, pre, tracks, _ = sim_folder
    out = tmp_path / "o"
    r = run(data, "--preintegrated", pre, "--tracks", tracks, "-o", out, "--solver", "fixed-lag", "--lag", lag)
    assert r.exit_code == 2  # click's usage error, before anything is read
    assert "Invalid value for '--lag'" in r.output and "(0, 100000] s" in r.output
    assert not out.exists()


def test_bad_lag_in_a_config_names_the_key(tmp_path):
    cfg = tmp_path / "o.yaml"
    cfg.write_text("solver: fixed-lag\nfixed_lag:\n  lag_s: 0\n")
    with pytest.raises(ConfigError, match=r"fixed_lag.lag_s.*must be in \(0, 100000\] s"):
        load_config(OptimizeConfig, cfg)


def test_the_track_span_does_not_apply_to_fixed_lag(sim40):
    """A fixed-lag window re-links no factor to a marginalised keyframe: vision.max_track_span (25 by
    default) changes nothing there."""
    problem, _, _ = sim40
    spans = [optimize(problem, load_config(OptimizeConfig, None, ["solver=fixed-lag", f"vision.max_track_span={s}"]))
             for s in (0, 50)]
    np.testing.assert_array_equal(spans[0].p, spans[1].p)
