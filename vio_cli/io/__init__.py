"""File I/O at the edges: EuRoC ASL folders, TUM trajectories, tracks, atomic writes."""

from vio_cli.io.atomic import atomic_output, atomic_savez, atomic_write_text
from vio_cli.io.errors import InputError

__all__ = ["InputError", "atomic_output", "atomic_write_text", "atomic_savez"]
