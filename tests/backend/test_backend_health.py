"""The online estimate's safeguards: still keyframes seen on a real IMU (its gyro bias corrected) and not
seen in slow motion, the health check that repairs a wrong factor, the final test that exits 3 on an
estimate it could not repair, and the CHOLESKY -> QR fallback."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from vio_cli.backend import graph as graph_module
from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.errors import BackendError
from vio_cli.backend.graph import GraphBuilder, KeyframeState
from vio_cli.backend.health import UpdateHealth
from vio_cli.backend.optimize import optimize
from vio_cli.backend.solvers.isam2 import Isam2Solver
from vio_cli.config import load_config
from vio_cli.data import interpolate_groundtruth
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import problem_from_simulation

STREAM = ["trajectory.still_start_s=3", "camera.keyframe_rate_hz=5", "camera.max_observations_per_frame=60",
          "camera.track_survival=0.9", "trajectory.max_duration_s=20"]
WRONG_STILL = 40  # a keyframe of the circle moving at 1 m/s


@pytest.fixture(scope="module")
def circle():
    ds = simulate_dataset(load_config(SimulationConfig, None, STREAM), 0)
    return ds, problem_from_simulation(ds)


def _newest_errors(res, ds) -> np.ndarray:
    return np.linalg.norm(res.p_newest - interpolate_groundtruth(ds.groundtruth, res.t_ns).p, axis=1)


@pytest.fixture
def wrong_still(monkeypatch):
    """Keyframe WRONG_STILL is taken for still (a no-motion factor while moving at 1 m/s)."""
    real = GraphBuilder.is_still
    monkeypatch.setattr(GraphBuilder, "is_still",
                        lambda self, i, latest, v: True if i == WRONG_STILL else real(self, i, latest, v))


def test_a_real_imus_still_start_is_seen_still(tmp_path):
    """EuRoC's gyro bias (0.08 rad/s) turns 0.016 rad in a 0.2 s interval, 3x NO_MOTION_MAX_ROTATION_RAD:
    the still test corrects the interval to the estimated bias, so the 3.5 s still start of
    euroc_v1_02_semireal gets its no-motion factors (none before) and the real-time estimate stays put."""
    from conftest import SHARED_DATA

    from vio_cli.studies.online import STREAMS, Start, cut, run_online

    folder = SHARED_DATA / "euroc_v1_02_semireal"
    if not folder.is_dir():
        pytest.skip(f"{folder} is absent (expected beside the clone in ../shared/data)")
    stream = next(s for s in STREAMS if s.shared)
    t0 = int(np.loadtxt(folder / "tracks.csv", delimiter=",", skiprows=1, max_rows=1, usecols=0, dtype=np.int64))
    run = run_online(cut(folder, Start("still", t0, t0 + int(12e9)), tmp_path, stream), "out", "auto")
    assert run.exit_code == 0 and run.init == "static" and run.health_failed == 0
    assert run.realtime_max_percent < 2.0  # measured 0.73 % of the 7.7 m; 4.5 m off before the fix
    info = yaml.safe_load((next(tmp_path.rglob("run.yaml"))).read_text())
    assert info["still_keyframes"] >= 15  # of the 17 in the 3.5 s still start at 5 Hz (0 before)
    assert info["qr_from_keyframe"] is None  # CHOLESKY all along


def test_slow_motion_is_not_still(circle, monkeypatch):
    """Far features move less than NO_MOTION_MAX_MEDIAN_PX at a walk; the estimated speed tells."""
    ds, problem = circle
    cfg = OptimizeConfig()
    graph = GraphBuilder(problem, cfg)
    ids, uv = graph.observations[5]
    monkeypatch.setattr(graph, "observations", {4: (ids, uv), 5: (ids, uv)})  # no image motion at all
    standing = KeyframeState(graph_module.gtsam.Pose3(), np.zeros(3), graph_module.make_bias(np.zeros(3), np.zeros(3)))
    walking = KeyframeState(standing.pose, np.array([0.3, 0.0, 0.0]), standing.bias)
    assert graph.is_still(5, standing, np.zeros(3))
    assert not graph.is_still(5, walking, np.zeros(3))
    assert not graph.is_still(5, standing, np.array([0.0, 0.1, 0.0]))  # the IMU predicts a take-off


def test_the_health_check_drops_a_wrong_no_motion_factor(circle, wrong_still):
    ds, problem = circle
    res = optimize(problem, OptimizeConfig())
    (event,) = res.health["events"]
    assert event["keyframe"] == WRONG_STILL and event["recovered"] and "IMU factor chi2" in event["failed"][0]
    assert event["actions"][0].startswith(f"dropped the no-motion factors of keyframe {WRONG_STILL}")
    assert res.health["final_consistent"]
    err = _newest_errors(res, ds)
    # measured: about 0.3 m for 20 keyframes after the repair, at most 0.37 m, 0.18 m at the end (0.20 m at
    # most before the settling updates, which move the start's linearisation point); unchecked it runs away
    assert err[WRONG_STILL + 3:].max() < 0.45
    assert res.timing_repair_ms[WRONG_STILL] > 0 and np.count_nonzero(res.timing_repair_ms) == 1

    unchecked = optimize(problem, load_config(OptimizeConfig, None, ["health.enabled=false"]))
    assert _newest_errors(unchecked, ds)[WRONG_STILL + 3:].max() > 2.0  # measured 11.7 m: it runs away


def test_a_final_estimate_it_could_not_repair_exits_3(circle, wrong_still, monkeypatch):
    ds, problem = circle
    monkeypatch.setattr(Isam2Solver, "repairs", False)
    with pytest.raises(BackendError, match=r"the final estimate is inconsistent: at keyframes 3\d-4\d .* mean chi2 "
                                           r"of 5 IMU factors .*first at keyframe 40: IMU factor chi2"):
        optimize(problem, OptimizeConfig())


def test_the_final_repair_drops_a_wrong_no_motion_factor_the_updates_missed(circle, wrong_still, monkeypatch):
    """No update's test fires (patched to pass), so the wrong no-motion factor is still in the graph at the
    end: the final test fails, its repair drops that factor, re-solves the whole graph, and the estimate
    passes and is right."""
    from vio_cli.backend import optimize as optimize_module

    ds, problem = circle
    passed = UpdateHealth(0, 0.0, 0, 0.0, 0.0)
    monkeypatch.setattr(optimize_module, "check_update", lambda *args: passed)
    res = optimize(problem, OptimizeConfig())
    repair = res.health["final_repair"]
    assert res.health["final_consistent"] and res.health["failed_updates"] == 0 and "final_warning" not in res.health
    assert "mean chi2 of 5 IMU factors" in repair["failed"] and repair["after"] == "consistent"
    assert repair["actions"][0].startswith(f"dropped the no-motion factors of keyframe {WRONG_STILL}")
    err = np.linalg.norm(res.p - interpolate_groundtruth(ds.groundtruth, res.t_ns).p, axis=1)
    assert err.max() < 0.15  # the final estimate without the wrong factor (its online one ran away)


def test_an_imu_noisier_than_its_model_is_a_warning_not_a_failure(circle, monkeypatch):
    """Where a real IMU vibrates beyond its noise model (MH_03's fast flight through the real front end:
    mean chi2 103-142 over 5 factors at a right estimate), the final test fails. Re-solved from scratch the
    estimate does not move and its vision factors agree, so optimize keeps it and says so; where the
    re-solve moves it and it still fails, optimize raises. Modelled by a final limit below the circle's
    own IMU chi2 (about 1.3: the simulator's IMU is quieter than its noise model)."""
    from vio_cli.backend import health as health_module
    from vio_cli.backend import optimize as optimize_module

    ds, problem = circle
    monkeypatch.setattr(health_module, "MAX_FINAL_IMU_CHI2", 1.0)
    res = optimize(problem, OptimizeConfig())
    health = res.health
    assert not health["final_consistent"] and "at the optimum" in health["final_warning"]
    assert "mean chi2 of 5 IMU factors" in health["final_repair"]["failed"]
    assert health["final_repair"]["actions"] == ["re-solved the whole graph"]
    assert health["final_repair"]["moved_m"] < 0.03  # measured 1.8 cm (FINAL_STABLE_SHIFT_M: 5 cm)
    err = np.linalg.norm(res.p - interpolate_groundtruth(ds.groundtruth, res.t_ns).p, axis=1)
    assert err.max() < 0.15

    monkeypatch.setattr(optimize_module, "FINAL_STABLE_SHIFT_M", 0.0)  # any move counts as moved
    with pytest.raises(BackendError, match=r"the final estimate is inconsistent: at keyframes .* re-solved \(re-solved "
                                           r"the whole graph; it moved up to .* m\) it still is: at keyframes"):
        optimize(problem, OptimizeConfig())


def _vio_optimize_warnings(tmp_path, marker: str) -> tuple[list[str], dict]:
    """`vio optimize --init groundtruth` on a 20 s simulated stream, exit 0: the output lines holding
    `marker`, and run.yaml's health."""
    from support import write_optimize_inputs

    from vio_cli.cli.main import cli

    data, pre, tracks, _ = write_optimize_inputs(tmp_path, 20.0, 0)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["optimize", str(data), "--preintegrated", str(pre), "--tracks", str(tracks),
                                   "-o", str(out), "--set", "init=groundtruth"])
    assert res.exit_code == 0, res.output
    assert (out / "trajectory.tum").is_file()
    return ([line for line in res.output.splitlines() if marker in line],
            yaml.safe_load((out / "run.yaml").read_text())["health"])


def test_vio_optimize_warns_in_one_line_when_it_recovered(tmp_path, wrong_still):
    warning, health = _vio_optimize_warnings(tmp_path, "health check failed")
    assert len(warning) == 1 and f"keyframe {WRONG_STILL}" in warning[0]
    assert health["failed_updates"] == 1 and health["repaired"] == 1 and health["final_consistent"]
    timing = np.loadtxt(tmp_path / "out" / "timing.csv", delimiter=",", comments="#", skiprows=1)
    assert timing.shape[1] == 6 and np.flatnonzero(timing[:, 5] > 0).tolist() == [WRONG_STILL]


def test_vio_optimize_warns_in_one_line_when_the_imu_exceeds_its_model(tmp_path, monkeypatch):
    from vio_cli.backend import health as health_module

    monkeypatch.setattr(health_module, "MAX_FINAL_IMU_CHI2", 1.0)  # as in the test above
    warning, health = _vio_optimize_warnings(tmp_path, "not vouched for")
    assert len(warning) == 1 and "at the optimum" in warning[0] and "(run.yaml: health)" in warning[0]
    assert not health["final_consistent"] and "at the optimum" in health["final_warning"]


class _IndeterminateOnce:
    """iSAM2 whose update at keyframe `at` raises what CHOLESKY raises on an indeterminate system (updates
    without new factors, the extra and relinearising ones, are not keyframes)."""

    def __init__(self, isam, at: int):
        self.isam, self.at, self.calls = isam, at, 0

    def update(self, *args):
        self.calls += bool(args) and args[0].size() > 0
        if self.calls == self.at + 1 and args and args[0].size() > 0:
            self.isam.update(*args)  # the factors and values go in, then the elimination fails
            raise RuntimeError("Indeterminant linear system detected while working near variable 7 (Symbol: v7).")
        return self.isam.update(*args)

    def __getattr__(self, name):
        return getattr(self.isam, name)


def test_cholesky_falls_back_to_qr_on_an_indeterminate_system(circle, monkeypatch):
    ds, problem = circle
    qr = optimize(problem, load_config(OptimizeConfig, None, ["isam2.factorization=QR",
                                                              "vision.linearization_mode=JACOBIAN_SVD"]))
    real_init = Isam2Solver.__init__

    def init(self, cfg, graph):
        real_init(self, cfg, graph)
        self.isam = _IndeterminateOnce(self.isam, 30)

    monkeypatch.setattr(Isam2Solver, "__init__", init)
    res = optimize(problem, OptimizeConfig())
    assert res.stats["fell_back_to_qr_at"] == 30
    gt = interpolate_groundtruth(ds.groundtruth, res.t_ns).p
    ate, ate_qr = (np.sqrt(np.mean(np.sum((r.p - gt) ** 2, axis=1))) for r in (res, qr))
    # as good as QR all along (they differ where each relinearised: measured 0.072 m against QR's 0.095 m)
    assert ate < 1.2 * ate_qr
