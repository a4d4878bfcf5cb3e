"""The CLI's view of a running stage: rich progress bars and warnings (vio_cli.pipeline.hooks.Hooks)."""

from __future__ import annotations

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.text import Text

from vio_cli.io.errors import collect_input_warnings
from vio_cli.pipeline.hooks import Hooks


class ProgressBars:
    """One bar per task, started at the task's first report (so that input errors found while loading
    print as one line, without a bar). Use as a context manager; `hooks` goes to the library.

    Warnings (the stage's hooks.warn and the readers' InputWarnings) are collected and printed once each,
    `warning: FILE: problem`, when the work is done, before the command's summary; after an error only
    the error's one line is printed."""

    def __init__(self, console: Console):
        self.console = console
        self.bars: Progress | None = None
        self.tasks: dict[str, int] = {}
        self.warnings: list[str] = []
        self.hooks = Hooks(progress=self.progress, warn=self.warn)

    def progress(self, task: str, done: int, total: int | None, info: str = "") -> None:
        if self.bars is None:
            # bars only on a terminal: in a log (a pipe, CI) rich leaves a line behind even when the bars are
            # removed, and stderr is to hold the error's one line then
            self.bars = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[info]}"), TimeElapsedColumn(), console=self.console,
                                 disable=not self.console.is_terminal)
            self.bars.start()
        if task not in self.tasks:
            self.tasks[task] = self.bars.add_task(task, total=total, info=info)
        self.bars.update(self.tasks[task], completed=done, total=total, info=info)

    def warn(self, message: str) -> None:
        if message not in self.warnings:
            self.warnings.append(message)

    def stop(self, keep: bool = True) -> None:
        """Stop the bars, leaving them on the screen (keep) or removing them."""
        if self.bars is not None:
            self.bars.live.transient = not keep
            self.bars.stop()
            self.bars = None
            self.tasks = {}

    def __enter__(self) -> "ProgressBars":
        self._collector = collect_input_warnings(pass_on=False)
        self._input_warnings = self._collector.__enter__()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.stop(keep=exc_type is None)  # an error is one line, without a half-done bar above it
        self._collector.__exit__(exc_type, exc, tb)
        if exc_type is None:
            for message in self._input_warnings:
                self.warn(message)
            for message in self.warnings:
                self.console.print(Text.assemble(("warning: ", "yellow"), message.replace("\n", "\\n")),
                                   soft_wrap=True, highlight=False)
