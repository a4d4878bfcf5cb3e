"""The one exception type for bad input: the CLI prints it as one line and exits 2 (subclasses may
choose another code: a numerical failure of the back end exits 3)."""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path


class _AboutInput:
    """What InputError and InputWarning hold: the file, optionally the line, and the problem; their
    message is ``FILE[:LINE]: problem`` (the problem alone without a file)."""

    def __init__(self, path: str | Path | None, problem: str, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        self.problem = problem
        where = "" if self.path is None else self.path + (f":{line}" if line is not None else "")
        super().__init__(f"{where}: {problem}" if where else problem)


class InputError(_AboutInput, Exception):
    """Bad input: names the file, optionally the line, and the problem.

    str(err) is the one-line message the CLI prints, e.g.
    ``mav0/imu0/data.csv:17: timestamp 1403 is not after the previous one (1404)``,
    and exit_code the CLI's exit code.
    """

    exit_code = 2


class InputWarning(_AboutInput, UserWarning):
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
