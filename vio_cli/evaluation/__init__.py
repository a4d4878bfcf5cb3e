"""Accuracy of trajectories against ground truth: ATE, RPE, the relative error of the paper's
Fig. 15, NEES (eq. 56-58), state and timing statistics. Built on evo (association, Umeyama, APE/RPE,
plotting); the 4-DoF alignment, the rpg relative error and NEES are written here.

The names below are imported when first used (PEP 562), so that `vio_cli.evaluation.config` can be
read without importing evo.
"""

import importlib

_EXPORTS = {
    "absolute_trajectory_error": "absolute", "EvaluateConfig": "config", "Estimate": "data",
    "GroundTruthTrajectory": "data", "Evaluation": "metrics", "evaluate": "metrics",
    "evaluate_estimates": "metrics", "load_estimate": "readers", "load_groundtruth": "readers",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
