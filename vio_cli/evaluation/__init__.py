"""Accuracy of trajectories against ground truth: ATE, RPE, the relative error of the paper's
Fig. 15, NEES (eq. 56-58), state and timing statistics. Built on evo (association, Umeyama, APE/RPE,
plotting); the 4-DoF alignment, the rpg relative error and NEES are written here."""

from vio_cli.evaluation.absolute import absolute_trajectory_error
from vio_cli.evaluation.config import EvaluateConfig
from vio_cli.evaluation.data import Estimate, GroundTruthTrajectory, PoseCovariances, States, Timing
from vio_cli.evaluation.evaluate import Evaluation, evaluate, evaluate_estimates, evaluate_files
from vio_cli.evaluation.readers import load_estimate, load_groundtruth

__all__ = ["absolute_trajectory_error", "EvaluateConfig", "Estimate", "GroundTruthTrajectory", "PoseCovariances",
           "States", "Timing", "Evaluation", "evaluate", "evaluate_estimates", "evaluate_files", "load_estimate", "load_groundtruth"]
