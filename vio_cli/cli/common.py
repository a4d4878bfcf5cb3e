"""Small helpers shared by the subcommands: the console, option parsing, config-derived choices."""

from __future__ import annotations

import typing

import click
from rich.console import Console

from vio_cli.config import Range, field_range

# diagnostics and tables go to stderr so that stdout stays clean for pipes
console = Console(stderr=True)


def choices(config_class, key: str) -> tuple[str, ...]:
    """The allowed values of a config key typed as a Literal (one source for the config and the CLI)."""
    return typing.get_args(typing.get_type_hints(config_class)[key])


class Number(click.ParamType):
    """A command-line number: finite and inside its physical Range (the same check and wording as a config
    key's; click's usage error names the option)."""

    name = "number"

    def __init__(self, rng: Range, integer: bool = False):
        self.range = rng
        self.integer = integer

    def get_metavar(self, param, ctx=None) -> str:
        return "INTEGER" if self.integer else "NUMBER"

    def convert(self, value, param, ctx):
        if isinstance(value, str):
            try:
                value = int(value) if self.integer else float(value)
            except ValueError:
                self.fail(f"expected {'an integer' if self.integer else 'a number'} in {self.range}, got {value!r}",
                          param, ctx)
        problem = self.range.problem(value)
        if problem is not None:
            self.fail(problem, param, ctx)
        return value


class InputPath(click.Path):
    """click.Path for an input, refusing an empty one: '' would be read as the current folder (Path(''))."""

    def convert(self, value, param, ctx):
        if isinstance(value, str) and value.strip() == "":
            self.fail("the path is empty", param, ctx)
        return super().convert(value, param, ctx)


def config_number(config_class, key: str, integer: bool = False) -> Number:
    """The option type of config key `key` of `config_class`: its declared Range (one source for both)."""
    return Number(field_range(config_class, key), integer)


def parse_vector3(value: str | None, name: str, rng: Range | None = None) -> tuple[float, float, float] | None:
    if value is None:
        return None
    try:
        v = tuple(float(x) for x in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected X,Y,Z numbers, got {value!r}", param_hint=name) from None
    if len(v) != 3 or not all(abs(x) < float("inf") for x in v):
        raise click.BadParameter(f"expected three finite numbers X,Y,Z, got {value!r}", param_hint=name)
    if rng is not None and rng.problem(v) is not None:
        raise click.BadParameter(rng.problem(v), param_hint=name)
    return v


def output_path(kind: str):
    """A click callback for an output option: an empty path (it would write into the current folder) and, for
    a file (`kind` "file"), a path ending in '/' (a folder) are one-line errors before any work
    (vio_cli.io.atomic.check_output_path)."""
    def check(ctx, param, value):
        if value is not None:
            from vio_cli.io.atomic import check_output_path

            check_output_path(value, kind, "/".join(param.opts))
        return value

    return check


config_option = click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
                             help="YAML config (defaults: the built-in values, as spelled out in configs/).")
set_option = click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
                          help="Override a config key (dotted), e.g. --set noise.gyro_noise_density=2e-4. Repeatable.")


def bag_source_options(func):
    """--imu-topic, --image-topic, --groundtruth-topic, --calibration, --clock: how to read a ROS bag given as
    DATASET (vio_cli.io.bag.BagDataset); the command receives them as one `source` dict (only what was set)."""
    options = [
        click.option("--imu-topic", default=None, help="Bag: the sensor_msgs/Imu topic (default: the bag's only one)."),
        click.option("--image-topic", default=None,
                     help="Bag: the sensor_msgs/Image or CompressedImage topic (default: the bag's only one, or "
                          "the camchain's rostopic)."),
        click.option("--groundtruth-topic", default=None,
                     help="Bag: the PoseStamped, TransformStamped or Odometry topic of the ground truth "
                          "(default: the bag's only one)."),
        click.option("--calibration", multiple=True, type=click.Path(dir_okay=False),
                     help="Bag: Kalibr camchain / imu YAML or EuRoC cam0 / imu0 sensor.yaml. Repeatable (default: "
                          "Kalibr's <bag>-camchain-imucam.yaml and <bag>-imu.yaml beside the bag)."),
        click.option("--clock", type=click.Choice(["header", "receive"]), default=None,
                     help="Bag: message times from the header stamps (default) or the bag's receive times."),
    ]

    def wrapper(*args, imu_topic, image_topic, groundtruth_topic, calibration, clock, **kwargs):
        source = {k: v for k, v in (("imu_topic", imu_topic), ("image_topic", image_topic),
                                    ("groundtruth_topic", groundtruth_topic),
                                    ("calibration", tuple(calibration) or None), ("clock", clock)) if v}
        return func(*args, source=source, **kwargs)

    import functools

    wrapped = functools.wraps(func)(wrapper)
    for option in reversed(options):
        wrapped = option(wrapped)
    return wrapped


def open_source(dataset: str, source: dict):
    """DATASET as the stages take it: its path, or with bag options given, the bag opened with them (a
    EuRoC folder takes none: one line saying so)."""
    if not source:
        return dataset
    from vio_cli.io.bag import is_bag
    from vio_cli.io.dataset import open_dataset
    from vio_cli.io.errors import InputError

    if not is_bag(dataset):
        raise InputError(dataset, f"--{next(iter(source)).replace('_', '-')} applies to a ROS bag; this is a folder")
    return open_dataset(dataset, **source)
