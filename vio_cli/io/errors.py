"""The one error hierarchy of vio-cli, and the warnings about input.

    VioError            a one-line message naming the file (optionally the line) and the problem
    ├── InputError      bad input: a missing or malformed file, option or config key    exit 2
    ├── OutputError     an output the file system refuses (a full disk, a read-only     exit 2
    │                   folder, a name too long), with the earlier outputs untouched
    └── NumericalError  the estimate failed on these inputs (the back end's             exit 3
                        BackendError), so that scripts tell it from malformed input

The CLI prints any VioError as one line, ``vio CMD: error: FILE[:LINE]: problem``, and exits with its
exit_code (signals: 130 / 143, vio_cli.cli.main). Domain code does not raise these for control flow: it
returns what it found (a result, None, a reason) and the caller that knows the file decides.
"""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path

EXIT_INPUT = 2
EXIT_OUTPUT = 2
EXIT_NUMERICAL = 3


class _AboutFile:
    """What VioError and InputWarning hold: the file, optionally the line, and the problem; their
    message is ``FILE[:LINE]: problem`` (the problem alone without a file)."""

    def __init__(self, path: str | Path | None, problem: str, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        self.problem = problem
        where = "" if self.path is None else self.path + (f":{line}" if line is not None else "")
        super().__init__(f"{where}: {problem}" if where else problem)

    def __reduce__(self):  # picklable whatever the subclass's __init__: a worker process's error, as raised
        return _rebuild_about_file, (type(self), self.path, self.problem, self.line)


def _rebuild_about_file(cls, path: str | None, problem: str, line: int | None):
    error = cls.__new__(cls)
    _AboutFile.__init__(error, path, problem, line)
    return error


class VioError(_AboutFile, Exception):
    """A failure the CLI reports as one line: str(err) is the message, exit_code the CLI's exit code."""

    exit_code = EXIT_INPUT


class InputError(VioError):
    """Bad input: names the file, optionally the line, and the problem, e.g.
    ``mav0/imu0/data.csv:17: timestamp 1403 is not after the previous one (1404)``."""

    exit_code = EXIT_INPUT


class OutputError(VioError):
    """An output that cannot be written (the file system refused it); names the output."""

    exit_code = EXIT_OUTPUT


class NumericalError(VioError):
    """The computation failed on these inputs (e.g. an indeterminate linear system, a runaway estimate)."""

    exit_code = EXIT_NUMERICAL


class InputWarning(_AboutFile, UserWarning):
    """Plausible but suspicious input (an IMU gap of seconds, a declared rate the data contradict, colour
    images): one line, ``FILE[:LINE]: problem``. Readers raise it through the `warnings` module
    (warn_input), so they stay pure; the CLI collects and prints them (collect_input_warnings)."""


def warn_input(path: str | Path | None, problem: str, line: int | None = None) -> None:
    """Report suspicious input (InputWarning) to whoever collects them (collect_input_warnings)."""
    warnings.warn(InputWarning(path, problem, line), stacklevel=2)


@contextlib.contextmanager
def collect_input_warnings(pass_on: bool = True):
    """Collect the InputWarnings raised inside, in order and each once, into the yielded list; on leaving
    without an error, pass them on to an enclosing collector (pass_on: so that a stage's run.yaml and the
    command's summary both see them; the outermost, which prints them, does not). Other warnings behave as
    outside."""
    collected: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        try:
            yield collected
        finally:
            others = []
            for w in caught:
                if isinstance(w.message, InputWarning):
                    if str(w.message) not in collected:
                        collected.append(str(w.message))
                else:
                    others.append(w)
    for w in others:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    for message in collected if pass_on else ():
        warnings.warn(InputWarning(None, message), stacklevel=3)
