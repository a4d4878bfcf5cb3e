"""`init: auto` (vio run's default, the Makefile's INIT=auto, `vio optimize --init auto`): static on a
still start, visual-inertial on a moving one, never the ground truth unless asked; what it chose and why,
and the initial state with its errors, in run.yaml, metrics.json, `vio evaluate`'s table and `vio report`;
motion that never excites the visual-inertial initialiser (a hover, a pure rotation) says so while it
waits and ends with exit 2 and the reason.

Measured: EuRoC V1_02's real IMU with synthetic tracks (`vio simulate --from`, seed 0): auto takes
static, ATE 0.0519 m, as `--init static`, against 0.0522 m from the ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from vio_cli.backend.init.auto import choose
from vio_cli.cli.main import cli
from vio_cli.config import load_config
from vio_cli.imu.config import StaticInitConfig
from vio_cli.io.dataset import open_dataset
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset


def _vio(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _ok(*args):
    res = _vio(*args)
    assert res.exit_code == 0, res.output
    return res


@pytest.mark.parametrize("still_s,expected", [(2.0, "static"), (0.0, "visual-inertial")])
def test_auto_chooses_from_the_imu_at_the_first_keyframe(still_s, expected):
    ds = simulate_dataset(load_config(SimulationConfig, None, [f"trajectory.still_start_s={still_s}",
                                                               "trajectory.max_duration_s=4"]), 0)
    choice = choose(ds.imu, int(ds.keyframe_t_ns[0]), StaticInitConfig())
    assert choice.method == expected
    assert choice.reason.startswith("still start" if expected == "static" else "moving start")
    assert "\n" not in choice.reason


def test_auto_chooses_on_real_euroc_imu(euroc_v1_01_static, euroc_v1_02_imu):
    """The EuRoC way: the MAV stands on the floor at the start (V1_01's first frames; V1_02's first
    seconds), and flies 10 s into V1_02."""
    cfg = StaticInitConfig()
    v101 = open_dataset(euroc_v1_01_static)
    assert choose(v101.imu(), int(v101.camera_frames().t_ns[0]), cfg).method == "static"
    imu = open_dataset(euroc_v1_02_imu).imu()
    assert choose(imu, int(imu.t_ns[0] + 0.5e9), cfg).method == "static"
    assert choose(imu, int(imu.t_ns[0] + 10e9), cfg).method == "visual-inertial"


def _initial_state(out: Path) -> dict:
    return yaml.safe_load((out / "run.yaml").read_text())["initial_state"]


def test_auto_on_a_euroc_still_start_is_static_with_its_ate(euroc_v1_02_imu, tmp_path):
    """`vio run` (init: auto) on EuRoC V1_02's real IMU with synthetic tracks picks static: the same
    trajectory as `vio optimize --init static`, and says so in run.yaml, metrics.json and vio report."""
    sim, out, static = tmp_path / "v102", tmp_path / "auto", tmp_path / "static"
    _ok("simulate", "-o", sim, "--from", euroc_v1_02_imu, "--seed", "0")
    res = _ok("run", sim, "-o", out, "--tracks")
    assert "init static" in res.output and "auto: still start" in res.output
    _ok("optimize", sim, "--preintegrated", out / "preintegrated.npz", "--tracks", sim / "tracks.csv", "-o", static,
        "--init", "static")
    assert (out / "trajectory.tum").read_bytes() == (static / "trajectory.tum").read_bytes()
    init = _initial_state(out)
    assert (init["requested"], init["source"], init["start_keyframe"]) == ("auto", "static", 0)
    assert init["reason"].startswith("still start") and "seconds" not in init  # wall-clock: timing.csv's
    from vio_cli.io.optimize_outputs import read_timing_csv

    assert read_timing_csv(out / "timing.csv").initialisation_s >= 0
    assert init["still_from_ns"] <= init["t_ns"] <= init["still_to_ns"]
    m = json.loads((out / "evaluation" / "metrics.json").read_text())
    assert m["ate_trans_rmse_m"] < 0.065  # measured 0.0519 m (0.0522 m from the ground truth)
    info = m["initialisation"]
    assert (info["requested"], info["method"], info["start_keyframe"]) == ("auto", "static", 0)
    assert info["errors_vs_groundtruth"]["gravity_direction_error_deg"] < 1.0  # measured 0.41 (the acc bias)
    assert info["errors_vs_groundtruth"]["velocity_error_m_s"] < 0.05
    assert m["nees"]["align"] == "same"  # its own world frame (yaw 0 at the start)
    _ok("report", tmp_path, "-o", tmp_path / "report")
    header, _, row = (tmp_path / "report.md").read_text().splitlines()[:3]
    cells = dict(zip([h.strip() for h in header.split("|")], [c.strip() for c in row.split("|")]))
    assert cells["init"] == "static"


def test_groundtruth_only_when_asked(tmp_path):
    """A simulated still start with ground truth: auto starts static (not from the ground truth), the
    evaluation's table shows it; init=groundtruth is still there for studies."""
    sim = tmp_path / "sim"
    _ok("simulate", "-o", sim, "--seed", "1", "--duration", "6", "--set", "trajectory.still_start_s=3")
    res = _ok("run", sim, "-o", tmp_path / "auto", "--tracks")
    assert "init static" in res.output and "initialisation" in res.output
    assert _initial_state(tmp_path / "auto")["source"] == "static"
    _ok("run", sim, "-o", tmp_path / "gt", "--tracks", "--set", "init=groundtruth")
    init = _initial_state(tmp_path / "gt")
    assert (init["requested"], init["source"]) == ("groundtruth", "groundtruth")
    m = json.loads((tmp_path / "gt" / "evaluation" / "metrics.json").read_text())
    assert m["initialisation"]["errors_vs_groundtruth"] is None and m["nees"]["align"] == "none"
    res = _ok("evaluate", tmp_path / "auto", sim, "-o", tmp_path / "eval", "--set", "plots.enabled=false")
    assert "initialisation" in res.output and "still start" in res.output


def test_a_groundtruth_without_biases_takes_a_still_starts_gyro_bias():
    """A ground truth without biases (EuRoC's machine hall: written as zero): on a still start the gyro
    bias is the still period's, to the tight prior a known bias has (the loose one let it wander and every
    still update relinearise: MH_03 from its still start, median update 15.4 -> 7.4 ms); on a moving start
    it stays unknown, with the loose prior."""
    from dataclasses import replace

    from vio_cli.backend.config import OptimizeConfig
    from vio_cli.backend.init import groundtruth
    from vio_cli.backend.init.context import InitContext

    ds = simulate_dataset(load_config(SimulationConfig, None, ["trajectory.still_start_s=3",
                                                                "trajectory.max_duration_s=8"]), 0)
    true_bg = ds.groundtruth.bg[0].copy()
    assert np.linalg.norm(true_bg) > 1e-3  # the simulated gyro has a bias to find

    class NoBiases:  # the dataset's ground truth with its biases written as zero
        def file(self, part):
            return "state_groundtruth_estimate0/data.csv"

        def has_groundtruth(self):
            return True

        def groundtruth(self):
            return replace(ds.groundtruth, bg=np.zeros_like(ds.groundtruth.bg), ba=np.zeros_like(ds.groundtruth.ba))

    def start_at(t_ns):
        return groundtruth.initial_state(InitContext(dataset=NoBiases(), t_ns=int(t_ns), pre=None, tracks=None,
                                                     camera=ds.camera_sensor, cfg=OptimizeConfig(), imu=ds.imu))

    still = start_at(ds.keyframe_t_ns[0])
    assert still.bias_sigmas is None and np.linalg.norm(still.bias_gyro - true_bg) < 2e-3
    assert "still period" in still.reason
    moving = start_at(ds.keyframe_t_ns[-5])
    assert moving.bias_sigmas[1] == groundtruth.UNKNOWN_GYRO_BIAS_SIGMA and not np.any(moving.bias_gyro)


# a hover too small for any baseline, and a pure rotation (the body turning about its origin: only the
# camera's lever arm translates)
NO_START = {"hover": ["trajectory.hover.amplitude=0.02"],
            "rotation": ["trajectory.hover.amplitude=0", "trajectory.hover.yaw_amplitude_deg=30"]}


@pytest.mark.parametrize("motion", sorted(NO_START))
def test_motion_that_never_excites_it_waits_then_exits_2(motion, tmp_path):
    sim, out = tmp_path / "sim", tmp_path / "out"
    _ok("simulate", "-o", sim, "--seed", "0", "--duration", "6", "--set", "trajectory.preset=hover",
        *[a for kv in NO_START[motion] for a in ("--set", kv)])
    res = _vio("run", sim, "-o", out, "--tracks")
    assert res.exit_code == 2, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)  # no traceback
    lines = [line for line in res.output.splitlines() if line.strip()]
    # the windows' refusals are warnings, printed when a command finishes; one that fails prints its error
    # line alone, which names the reason (the library's warn() hears every refusal: tests/backend/test_vi_init.py)
    assert not [line for line in lines if "waiting (window from keyframe" in line]
    error = [line for line in lines if "error:" in line]
    assert len(error) == 1
    assert "--init auto chose visual-inertial (moving start" in error[0]
    assert "no window of 8 keyframes excites it" in error[0]
    if motion == "rotation":
        assert "too little parallax" in error[0]
    assert not (out / "trajectory.tum").exists()
    # asked for explicitly, the same: one line, exit 2
    res = _vio("optimize", sim, "--preintegrated", out / "preintegrated.npz", "--tracks", sim / "tracks.csv",
               "-o", tmp_path / "vi", "--init", "visual-inertial")
    assert res.exit_code == 2 and "--init visual-inertial: no window" in res.output
    assert np.all([not (tmp_path / "vi" / name).exists() for name in ("trajectory.tum", "run.yaml")])
