"""Small helpers shared by the subcommands (option parsing, console)."""

from __future__ import annotations

import click
import numpy as np
from rich.console import Console

# diagnostics and tables go to stderr so that stdout stays clean for pipes
console = Console(stderr=True)


def parse_vector3(value: str | None, name: str) -> np.ndarray | None:
    if value is None:
        return None
    try:
        v = np.array([float(x) for x in value.split(",")])
    except ValueError:
        raise click.BadParameter(f"expected X,Y,Z numbers, got {value!r}", param_hint=name) from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise click.BadParameter(f"expected three finite numbers X,Y,Z, got {value!r}", param_hint=name)
    return v


config_option = click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                             help="YAML config (defaults: the built-in values, as spelled out in configs/).")
set_option = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                          help="Override a config key (dotted), e.g. --set noise.gyro_noise_density=2e-4. Repeatable.")
