"""Small helpers shared by the subcommands: the console, option parsing, config-derived choices."""

from __future__ import annotations

import typing

import click
from rich.console import Console

# diagnostics and tables go to stderr so that stdout stays clean for pipes
console = Console(stderr=True)


def choices(config_class, key: str) -> tuple[str, ...]:
    """The allowed values of a config key typed as a Literal (one source for the config and the CLI)."""
    return typing.get_args(typing.get_type_hints(config_class)[key])


def parse_vector3(value: str | None, name: str) -> tuple[float, float, float] | None:
    if value is None:
        return None
    try:
        v = tuple(float(x) for x in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected X,Y,Z numbers, got {value!r}", param_hint=name) from None
    if len(v) != 3 or not all(abs(x) < float("inf") for x in v):
        raise click.BadParameter(f"expected three finite numbers X,Y,Z, got {value!r}", param_hint=name)
    return v


config_option = click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                             help="YAML config (defaults: the built-in values, as spelled out in configs/).")
set_option = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                          help="Override a config key (dotted), e.g. --set noise.gyro_noise_density=2e-4. Repeatable.")
