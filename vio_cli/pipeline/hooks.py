"""How a stage reports while it runs: progress of its tasks and warnings. The CLI shows progress bars
(vio_cli.cli.progress); library callers may pass nothing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


def _ignore(*args, **kwargs) -> None:
    return None


@dataclass(frozen=True)
class Hooks:
    # progress(task, done, total, info): `done` of `total` (None: unknown) units of `task` are done;
    # info is a short text to show beside it (a rate, a count)
    progress: Callable[[str, int, int | None, str], None] = _ignore
    warn: Callable[[str], None] = _ignore  # a one-line warning


SILENT = Hooks()
