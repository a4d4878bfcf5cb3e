"""Strict reader for the numeric CSV files of EuRoC folders, TUM files and tracks.

Fast path: numpy's C parser. When it refuses a file, a line-by-line pass finds the
first bad line so the error names it. Either way NaN/inf values and non-increasing
timestamps are reported with their line number.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from vio_cli.io.errors import InputError
from vio_cli.io.textfile import read_input_text


def _data_lines(text: str, comment: str) -> tuple[list[str], list[int]]:
    """Non-empty, non-comment lines and their 1-based line numbers."""
    lines, numbers = [], []
    for n, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith(comment):
            continue
        lines.append(s)
        numbers.append(n)
    return lines, numbers


def _diagnose(path: Path, lines: list[str], numbers: list[int], ncols: int, delimiter: str | None,
              int_first: bool) -> None:
    """Raise InputError for the first malformed line (called when the fast parse failed)."""
    for s, n in zip(lines, numbers):
        fields = s.split(delimiter) if delimiter else s.split()
        if len(fields) != ncols:
            raise InputError(path, f"expected {ncols} columns, found {len(fields)}", line=n)
        for k, f in enumerate(fields):
            integer = k == 0 and int_first
            try:
                # Python's int()/float() accept digit separators ("1_000") that numpy's parser
                # refuses; reject them here too so the failing line is the one reported
                if "_" in f:
                    raise ValueError
                value = int(f) if integer else float(f)
            except ValueError:
                kind = "an integer timestamp" if integer else "a number"
                raise InputError(path, f"column {k + 1} is not {kind}: {f.strip()!r}", line=n) from None
            if integer and not -2 ** 63 <= value < 2 ** 63:
                raise InputError(path, f"column 1: timestamp {value} is out of the int64 range", line=n)
    raise InputError(path, "could not be parsed as numeric CSV")


def _refuse_cut_last_line(path: Path, text: str, lines: list[str], last_number: int, delimiter: str | None) -> None:
    """A file whose last line has no newline and ends in a number shorter than every value of its column in
    the lines before was cut in the middle of that number (an interrupted copy or download): it parses,
    but the value is wrong. Refuse it rather than read a truncated measurement."""
    if text.endswith("\n") or len(lines) < 3:
        return
    def last_field(s: str) -> str:
        return (s.split(delimiter) if delimiter else s.split())[-1].strip()
    before = [len(last_field(s)) for s in lines[-51:-1]]
    cut = last_field(lines[-1])
    if len(cut) < min(before):
        raise InputError(path, f"the last line is cut off: no newline at its end and its last value {cut!r} is "
                               f"shorter than any in the lines before (an interrupted copy or download?)",
                         line=last_number)


def read_numeric_table(path: str | Path, ncols: int, *, delimiter: str | None = ",", comment: str = "#",
                       int_first: bool = True, increasing_first: bool = True,
                       allow_empty: bool = False, header_prefix: str | None = None):
    """Read a numeric table with `ncols` columns.

    Returns (first_column, rest, line_numbers): first column as int64 when
    `int_first` (nanosecond timestamps lose digits as float64) else float64, the other
    columns as an (N, ncols-1) float64 array, and the source line of every row.
    `header_prefix`: a first line starting with it (e.g. "timestamp_ns") is a header.
    """
    path = Path(path)
    text = read_input_text(path)
    if header_prefix is not None:
        first = text.split("\n", 1)[0].strip()
        if first.startswith(header_prefix):
            text = "\n" + (text.split("\n", 1)[1] if "\n" in text else "")
        else:
            raise InputError(path, f"missing header line starting with {header_prefix!r}", line=1)
    lines, numbers = _data_lines(text, comment)
    if not lines:
        if allow_empty:
            return (np.zeros(0, np.int64 if int_first else float), np.zeros((0, ncols - 1)), np.zeros(0, int))
        raise InputError(path, "no data rows")
    body = "\n".join(lines)
    try:
        table = np.loadtxt(io.StringIO(body), delimiter=delimiter, dtype=float, ndmin=2)
        if table.shape[1] != ncols:
            raise ValueError
        if int_first:
            first_col = np.loadtxt(io.StringIO(body), delimiter=delimiter, dtype=np.int64, usecols=0, ndmin=1)
        else:
            first_col = table[:, 0]
    except ValueError:
        _diagnose(path, lines, numbers, ncols, delimiter, int_first)
        raise  # unreachable: _diagnose always raises
    _refuse_cut_last_line(path, text, lines, numbers[-1] if numbers else 0, delimiter)
    rest = table[:, 1:]
    numbers = np.asarray(numbers)
    bad = ~np.isfinite(table).all(axis=1)
    if bad.any():
        raise InputError(path, "NaN or infinite value", line=int(numbers[np.argmax(bad)]))
    if increasing_first and len(first_col) > 1:
        back = np.diff(first_col) <= 0
        if back.any():
            k = int(np.argmax(back)) + 1
            raise InputError(path, f"timestamp {first_col[k]} is not after the previous one ({first_col[k - 1]})",
                             line=int(numbers[k]))
    return first_col, rest, numbers


def checked_unit_quaternions(q: np.ndarray, path: Path, lines: np.ndarray) -> np.ndarray:
    """Quaternion rows normalised; InputError naming the line of the first one that is not unit
    (norm off by more than 1e-3: a wrong column order or a truncated value, not round-off)."""
    norm = np.linalg.norm(q, axis=1)
    bad = np.abs(norm - 1.0) > 1e-3
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(path, f"quaternion is not unit (norm {norm[k]:.6f})", line=int(lines[k]))
    return q / norm[:, None]
