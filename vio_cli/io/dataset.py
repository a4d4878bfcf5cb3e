"""Open a recording once, whatever its format, as a vio_cli.data.Dataset."""

from __future__ import annotations

from pathlib import Path

from vio_cli.data import Dataset
from vio_cli.io.errors import InputError
from vio_cli.io.euroc import EurocDataset, is_asl_folder


def open_dataset(path: str | Path) -> Dataset:
    """The dataset at `path`: a EuRoC ASL folder (the folder holding mav0/, or mav0/ itself)."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "dataset folder not found")
    if is_asl_folder(path):
        return EurocDataset(path)
    raise InputError(path, "not a EuRoC ASL folder (no mav0/ inside)")
