"""The data that flows between the stages, as small frozen dataclasses of numpy arrays (no I/O).

Sensors and recordings (`ImuSamples`, `ImuSensor`, `CameraSensor`, `CameraFrames`, `GroundTruth`),
what the stages produce (`Tracks`, `Preintegrated`, `OptimizeResult`, `Trajectory`), and the `Dataset`
interface every data source implements (vio_cli.io.dataset.open_dataset returns one).
"""

from vio_cli.data.dataset import Dataset
from vio_cli.data.estimate import OptimizeResult, PoseCovariances, UpdateTimes
from vio_cli.data.groundtruth import GroundTruth, interpolate_groundtruth
from vio_cli.data.preintegrated import Preintegrated
from vio_cli.data.sensors import CameraFrames, CameraSensor, Frame, ImuSamples, ImuSensor
from vio_cli.data.tracks import FrontendStats, Tracks
from vio_cli.data.trajectory import Trajectory

__all__ = ["CameraFrames", "CameraSensor", "Dataset", "Frame", "FrontendStats", "GroundTruth", "ImuSamples",
           "ImuSensor", "OptimizeResult", "PoseCovariances", "Preintegrated", "Tracks", "Trajectory", "UpdateTimes",
           "interpolate_groundtruth"]
