"""Open a recording once, whatever its format, as a vio_cli.data.Dataset."""

from __future__ import annotations

from pathlib import Path

from vio_cli.data import Dataset
from vio_cli.io.euroc import EurocDataset


def open_dataset(path: str | Path, **bag_options) -> Dataset:
    """The dataset at `path`: a ROS bag (a .bag or .mcap file, or a ROS 2 bag folder with its
    metadata.yaml; `bag_options` go to vio_cli.io.bag.BagDataset: topics, calibration files, clock)
    or a EuRoC ASL folder (the folder holding mav0/, or mav0/ itself). A Dataset is returned as it is."""
    from vio_cli.io.bag import is_bag

    if not isinstance(path, (str, Path)):  # already a Dataset (e.g. a bag opened with its options)
        return path
    if is_bag(path):
        from vio_cli.io.bag import BagDataset

        return BagDataset(Path(path), **bag_options)
    return EurocDataset(Path(path))
