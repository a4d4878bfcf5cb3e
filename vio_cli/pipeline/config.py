"""configs/pipeline.yaml: which config each stage uses and how the stages are chained."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from vio_cli.backend.config import InitSource
from vio_cli.evaluation.config import AlignmentMethod


@dataclass(frozen=True)
class PipelineConfig:
    # per-stage config files (Kimera-style: one parameter file per module); paths are
    # relative to this file; null = the stage's built-in defaults
    track: str | None = "frontend.yaml"
    preintegrate: str | None = "imu.yaml"
    optimize: str | None = "optimize.yaml"
    evaluate: str | None = "evaluate.yaml"
    # bias the preintegration linearises about: zero (the back end estimates it and
    # corrects to first order, eq. 44), or the ground truth's (studies only)
    preintegration_bias: Literal["zero", "groundtruth"] = "zero"
    # first state of the back end: groundtruth where the dataset has it, else static
    init: Literal["auto", InitSource] = "auto"
    # alignment for `vio evaluate`
    align: AlignmentMethod = "posyaw"
