"""Open a recording once, whatever its format, as a vio_cli.data.Dataset."""

from __future__ import annotations

from pathlib import Path

from vio_cli.data import Dataset
from vio_cli.io.euroc import EurocDataset


def open_dataset(path: str | Path) -> Dataset:
    """The dataset at `path`: a EuRoC ASL folder (the folder holding mav0/, or mav0/ itself).
    Another format is one more branch here, recognising its files and returning its Dataset."""
    return EurocDataset(Path(path))
