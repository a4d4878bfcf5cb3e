"""The one exception type for bad input: the CLI prints it as one line and exits 2 (subclasses may
choose another code: a numerical failure of the back end exits 3)."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input: names the file, optionally the line, and the problem.

    str(err) is the one-line message the CLI prints, e.g.
    ``mav0/imu0/data.csv:17: timestamp 1403 is not after the previous one (1404)``,
    and exit_code the CLI's exit code.
    """

    exit_code = 2

    def __init__(self, path: str | Path | None, problem: str, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        self.problem = problem
        where = "" if self.path is None else self.path + (f":{line}" if line is not None else "")
        super().__init__(f"{where}: {problem}" if where else problem)
