"""The files in configs/: each spells out its stage's built-in defaults (or, for presets, loads and
validates), and every stage config named by configs/pipeline.yaml exists."""

from __future__ import annotations

from pathlib import Path

import pytest

from vio_cli.backend.config import OptimizeConfig
from vio_cli.calibration.config import CalibrateConfig
from vio_cli.config import load_config
from vio_cli.evaluation.config import EvaluateConfig
from vio_cli.frontend.config import FrontendConfig
from vio_cli.imu.config import ImuConfig
from vio_cli.pipeline.config import PipelineConfig
from vio_cli.simulation.config import SimulationConfig

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

DEFAULTS = {"frontend.yaml": FrontendConfig, "imu.yaml": ImuConfig, "optimize.yaml": OptimizeConfig,
            "evaluate.yaml": EvaluateConfig, "simulation.yaml": SimulationConfig, "pipeline.yaml": PipelineConfig,
            "calibrate.yaml": CalibrateConfig}
PRESETS = {"optimize_local_map.yaml": OptimizeConfig, "sample.yaml": SimulationConfig}


@pytest.mark.parametrize("name", sorted(DEFAULTS))
def test_config_file_equals_the_defaults(name):
    cls = DEFAULTS[name]
    assert load_config(cls, CONFIGS / name) == cls() == load_config(cls, None)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_preset_loads_and_differs_from_the_defaults(name):
    cls = PRESETS[name]
    assert load_config(cls, CONFIGS / name) != cls()


def test_every_config_file_is_covered_and_the_pipeline_names_existing_ones():
    assert {p.name for p in CONFIGS.glob("*.yaml")} == set(DEFAULTS) | set(PRESETS)
    cfg = load_config(PipelineConfig, CONFIGS / "pipeline.yaml")
    for stage in ("track", "preintegrate", "optimize", "evaluate"):
        assert (CONFIGS / getattr(cfg, stage)).is_file(), stage


@pytest.mark.parametrize("value", [".inf", "-.inf", ".nan", "1e400", "[.inf,0,0]"])
def test_non_finite_numbers_are_refused_naming_the_key(value):
    from vio_cli.config import ConfigError, load_config
    from vio_cli.frontend.config import FrontendConfig

    key = "tracking.gyro_bias" if value.startswith("[") else "detection.min_distance_px"
    with pytest.raises(ConfigError, match=rf"key '{key}(\[0\])?' must be a finite number"):
        load_config(FrontendConfig, None, [f"{key}={value}"])
