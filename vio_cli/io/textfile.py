"""Reading text inputs with errors that name the file (and the line, for YAML)."""

from __future__ import annotations

from pathlib import Path

import yaml

from vio_cli.io.errors import InputError


def read_input_text(path: str | Path, what: str = "file", error: type[InputError] = InputError) -> str:
    path = Path(path)
    if not path.is_file():
        raise error(path, f"{what} not found")
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise error(path, f"cannot read: {exc}") from None


def parse_yaml_mapping(text: str, path: str | Path, error: type[InputError] = InputError) -> dict:
    """A YAML document that must be a mapping (an empty document is an empty mapping)."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise error(path, f"invalid YAML: {getattr(exc, 'problem', exc)}",
                    line=None if mark is None else mark.line + 1) from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise error(path, "expected a YAML mapping")
    return doc
