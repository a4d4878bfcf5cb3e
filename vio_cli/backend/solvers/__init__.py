"""The solvers of `vio optimize`, one module each; a module's name is the solver's name (`fixed_lag.py`
is `--solver fixed-lag`), and it defines SOLVER, a subclass of base.Solver. A new solver is one new
module here."""

from __future__ import annotations

import importlib
import pkgutil

_NOT_SOLVERS = {"base"}


def solver_names() -> tuple[str, ...]:
    """The solvers there are (without importing them: they import GTSAM)."""
    return tuple(sorted(m.name.replace("_", "-") for m in pkgutil.iter_modules(__path__)
                        if m.name not in _NOT_SOLVERS and not m.name.startswith("_")))


def solver_class(name: str):
    """The Solver subclass of solver `name`."""
    if name not in solver_names():
        raise ValueError(f"unknown solver {name!r} (known: {', '.join(solver_names())})")
    return importlib.import_module(f"{__name__}.{name.replace('-', '_')}").SOLVER
