"""configs/pipeline.yaml: which config each stage uses and how the stages are chained."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from vio_cli.backend.config import InitRequest
from vio_cli.config import setting
from vio_cli.evaluation.config import AlignmentMethod


@dataclass(frozen=True)
class PipelineConfig:
    """`vio run`: which config file each stage reads and how the stages are chained."""

    # per-stage config files (Kimera-style: one parameter file per module); paths are
    # relative to this file; null = the stage's built-in defaults
    track: str | None = setting("frontend.yaml", "config file of vio track, relative to this file; null: the built-in "
                                                 "defaults")
    preintegrate: str | None = setting("imu.yaml", "... of vio preintegrate")
    optimize: str | None = setting("optimize.yaml", "... of vio optimize")
    evaluate: str | None = setting("evaluate.yaml", "... of vio evaluate")
    # bias the preintegration linearises about: zero (the back end estimates it and
    # corrects to first order, eq. 44), or the ground truth's (studies only)
    preintegration_bias: Literal["zero", "groundtruth"] = setting("zero", "bias the preintegration linearises about: "
                                                                          "zero, or the ground truth's (studies)")
    # first state of the back end: auto = static where the IMU stands still at the first keyframe,
    # else visual-inertial (decided by the optimize stage: backend.init.auto); the
    # ground truth only when asked for (groundtruth: studies)
    init: InitRequest = setting("auto", "first state of the back end (optimize's init): auto, static, visual-inertial "
                                        "or groundtruth")
    align: AlignmentMethod = setting("posyaw", "ATE alignment of vio evaluate")
    # the back end beside the front end, in a second process, where it can (pipeline.stream); the files are
    # the same either way
    stream: bool = setting(True, "run the back end beside the front end where it can (same files, sooner); false: "
                                 "the stages take turns")
