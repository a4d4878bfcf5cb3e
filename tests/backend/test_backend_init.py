"""The initialisers behind one interface: the modules of vio_cli/backend/init are what --init takes (the
config and the CLI take their names from there), each declares the dataset parts it reads, and those
declarations alone decide what the stage graph, `vio optimize` and the Makefile's helper read; an
initialiser written in the test is found by its name and runs like the shipped ones."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from vio_cli.backend import init
from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.init.__main__ import main as init_files_main
from vio_cli.cli.common import choices
from vio_cli.cli.main import cli
from vio_cli.config import ConfigError, load_config
from vio_cli.pipeline.config import PipelineConfig
from vio_cli.pipeline.optimize import load_problem
from vio_cli.pipeline.stage_graph import OPTIMIZE, dataset_parts

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_data"
INIT_DIR = Path(init.__file__).parent

# an initialiser written against the interface alone: a constant state (level, at rest, no bias) at the
# first keyframe, declaring a dataset part no shipped initialiser reads
CONSTANT_START = '''
import numpy as np

from vio_cli.backend.init.state import InitialState

NEEDS = ("imu_sensor",)


def initial_state(context):
    return InitialState(context.t_ns, np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3),
                        "constant-start")
'''


def test_initialiser_names_are_the_modules_and_the_config_and_cli_use_them():
    modules = {p.stem.replace("_", "-") for p in INIT_DIR.glob("*.py") if p.stem not in ("__init__", "__main__",
                                                                                          "state", "context")}
    modules |= {p.parent.name.replace("_", "-") for p in INIT_DIR.glob("*/__init__.py")}
    assert set(init.init_names()) == modules == {"auto", "groundtruth", "static", "visual-inertial"}
    assert choices(OptimizeConfig, "init") == choices(PipelineConfig, "init") == init.init_names()
    for name in init.init_names():
        assert callable(init.init_module(name).initial_state)
    with pytest.raises(ConfigError, match="key 'init' must be one of auto, groundtruth, static, visual-inertial"):
        load_config(OptimizeConfig, None, ["init=bogus"])
    with pytest.raises(ValueError, match="unknown initialiser 'bogus'"):
        init.init_module("bogus")
    from vio_cli.cli.commands.optimize import command

    option = next(p for p in command.params if p.name == "init")
    assert tuple(option.type.choices) == init.init_names()


def test_needs_are_declared_and_auto_needs_what_its_choice_and_both_candidates_read():
    from vio_cli.backend.init import auto

    assert init.needs("groundtruth") == ("imu", "groundtruth")  # the IMU: a still start's gyro bias
    assert init.needs("static") == ("imu",)
    assert init.needs("visual-inertial") == ()
    assert init.needs("auto") == ("imu",)
    candidates = {p for name in (auto.STILL_START, auto.MOVING_START) for p in init.needs(name)}
    assert candidates | {"imu"} == set(init.needs("auto"))
    # the stage graph: the optimize stage's dataset parts are the camera's, the initialiser's and the raw
    # IMU samples for GTSAM's IMU factor
    for name in init.init_names():
        assert dataset_parts(OPTIMIZE, init=name) == ("camera_sensor", *init.needs(name))
    assert dataset_parts(OPTIMIZE, init="groundtruth", imu_factor="gtsam") == ("camera_sensor", "imu", "groundtruth")
    assert dataset_parts(OPTIMIZE, init="visual-inertial", imu_factor="gtsam") == ("camera_sensor", "imu")


def test_the_makefile_helper_prints_the_files_of_the_needs(capsys):
    assert init_files_main([str(SAMPLE), "groundtruth"]) == 0
    assert capsys.readouterr().out.splitlines() == [str(SAMPLE / "mav0" / "imu0" / "data.csv"),
                                                    str(SAMPLE / "mav0" / "state_groundtruth_estimate0" / "data.csv")]
    assert init_files_main([str(SAMPLE), "visual-inertial"]) == 0
    assert capsys.readouterr().out == ""
    assert init_files_main([str(SAMPLE.parent / "no_such_dataset"), "auto"]) == 2
    assert "no_such_dataset" in capsys.readouterr().err


@pytest.fixture
def constant_start(tmp_path, monkeypatch):
    """backend/init with one more module, constant_start.py (`--init constant-start`), from tmp_path."""
    folder = tmp_path / "initialisers"
    folder.mkdir()
    (folder / "constant_start.py").write_text(CONSTANT_START)
    monkeypatch.setattr(init, "__path__", [*init.__path__, str(folder)])
    yield "constant-start"
    sys.modules.pop("vio_cli.backend.init.constant_start", None)


@pytest.mark.skipif(not (SAMPLE / "mav0").is_dir(), reason="sample_data/ is absent")
def test_an_initialiser_written_in_the_test_is_found_by_name_and_its_needs_drive_the_reads(constant_start,
                                                                                           tmp_path, capsys):
    assert constant_start in init.init_names()
    assert init.needs(constant_start) == ("imu_sensor",)
    assert dataset_parts(OPTIMIZE, init=constant_start) == ("camera_sensor", "imu_sensor")
    assert dataset_parts(OPTIMIZE, init=constant_start, imu_factor="gtsam") == ("camera_sensor", "imu", "imu_sensor")
    assert init_files_main([str(SAMPLE), constant_start]) == 0  # what the Makefile's rule depends on
    assert capsys.readouterr().out.splitlines() == [str(SAMPLE / "mav0" / "imu0" / "sensor.yaml")]

    pre = tmp_path / "pre.npz"
    res = CliRunner().invoke(cli, ["preintegrate", str(SAMPLE), "--keyframes", str(SAMPLE / "tracks.csv"),
                                   "-o", str(pre)])
    assert res.exit_code == 0, res.output
    cfg = replace(OptimizeConfig(), init=constant_start)
    problem, inputs = load_problem(SAMPLE, pre, SAMPLE / "tracks.csv", cfg)
    state = problem.initial
    assert (state.source, state.requested, state.reason) == ("constant-start", "constant-start",
                                                             "--init constant-start asked for")
    assert state.t_ns == int(problem.pre.t_i_ns[0]) and np.array_equal(state.R, np.eye(3))
    # the stage read what the initialiser declared, and nothing it did not (the IMU samples: not needed)
    assert list(inputs) == ["preintegrated", "tracks", "cam0_sensor", "imu_sensor"]
    assert inputs["imu_sensor"] == SAMPLE / "mav0" / "imu0" / "sensor.yaml"
    assert problem.imu is None
