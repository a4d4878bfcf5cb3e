"""Sweeps of independent work items (Monte Carlo seeds; sequences x configs) in parallel: on every
core of this machine (a process pool, the default), or on a Dask cluster (`scheduler` =
"tcp://HOST:8786", dask.distributed: its workers may be other machines; a worker that dies has its
items re-run by Dask).

Every item is a call fn(*args) of a module-level function returning the bytes of the item's result
file. The driver writes each result, atomically, to OUT/items/KEY-DIGEST.SUFFIX as it arrives (DIGEST:
of the function and its arguments, so that a changed config never reuses an old result), so:
- the results land in the same layout however the sweep ran (serial, pool or Dask), and an
  aggregate computed from them in key order is byte-identical;
- a re-run skips the items whose file exists;
- an item that fails is reported with its key (its seed, its sequence) and the others go on.
"""

from __future__ import annotations

import hashlib
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import Callable, Sequence

from vio_cli.io.atomic import check_output_dir, write_files
from vio_cli.io.errors import InputError


@dataclass(frozen=True)
class SweepItem:
    key: str  # unique and file-safe: the result is items/KEY-DIGEST.SUFFIX
    args: tuple


@dataclass(frozen=True)
class SweepOptions:
    workers: int | None = None  # processes of the local pool (None: every core; 1: serial, in this process)
    scheduler: str | None = None  # a Dask scheduler's address: run there instead of the local pool


@dataclass
class SweepResult:
    items_dir: Path
    finished: dict[str, Path] = field(default_factory=dict)  # key -> result file (this run or an earlier one)
    skipped: list[str] = field(default_factory=list)  # finished before this run
    failed: dict[str, str] = field(default_factory=dict)  # key -> one-line reason

    def describe(self) -> str:
        text = f"{len(self.finished)} items finished ({len(self.skipped)} from an earlier run) in {self.items_dir}"
        if self.failed:
            text += f"; {len(self.failed)} failed: " + "; ".join(f"{k}: {v}" for k, v in sorted(self.failed.items()))
        return text


def item_file_name(fn: Callable, item: SweepItem, suffix: str) -> str:
    """KEY-DIGEST.SUFFIX: DIGEST is of fn's qualified name and repr(item.args)."""
    digest = hashlib.sha256(f"{fn.__module__}.{fn.__qualname__}{item.args!r}".encode()).hexdigest()[:12]
    return f"{item.key}-{digest}{suffix}"


def _reason(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".strip().replace("\n", " ")
    return text if len(text) <= 300 else text[:297] + "..."


def run_sweep(fn: Callable[..., bytes], items: Sequence[SweepItem], out_dir: str | Path, suffix: str,
              options: SweepOptions = SweepOptions(),
              on_item: Callable[[str, bool], None] | None = None, preload: Sequence[str] = ()) -> SweepResult:
    """Run fn(*item.args) for every item not finished yet; on_item(key, ok) after each. `preload`: modules
    the local pool's workers import before their first item (fn's own module always)."""
    keys = [it.key for it in items]
    if len(set(keys)) != len(keys):
        raise ValueError("sweep item keys must be unique")
    # made by the first finished item (write_files): a sweep refused before any item ran (a Dask scheduler
    # that does not answer) leaves no folder behind; a file in the way is refused now
    items_dir = check_output_dir(Path(out_dir) / "items")
    result = SweepResult(items_dir)
    todo = []
    names = {it.key: item_file_name(fn, it, suffix) for it in items}
    for it in items:
        path = items_dir / names[it.key]
        if path.exists():
            result.finished[it.key] = path
            result.skipped.append(it.key)
        else:
            todo.append(it)

    def done(key: str, data: bytes | None, exc: BaseException | None) -> None:
        if exc is None:
            result.finished[key] = write_files(items_dir, {names[key]: data})[0]
        else:
            result.failed[key] = _reason(exc)
        if on_item is not None:
            on_item(key, exc is None)

    if not todo:
        return result
    if options.scheduler is not None:
        _run_dask(fn, todo, options.scheduler, done)
    elif options.workers == 1 or len(todo) == 1:
        for it in todo:
            try:
                data = fn(*it.args)
            except Exception as exc:  # an item's failure is reported, the others go on
                done(it.key, None, exc)
            else:
                done(it.key, data, None)
    else:
        workers = min(options.workers or os.cpu_count() or 1, len(todo))
        # forkserver: workers forked from a fresh server process (not from the driver, whose threads -- GTSAM's
        # TBB pool, OpenCV's -- a plain fork would copy half-alive), with the heavy modules imported once there
        ctx = get_context("forkserver" if "forkserver" in get_all_start_methods() else "spawn")
        if ctx.get_start_method() == "forkserver":
            ctx.set_forkserver_preload([fn.__module__, *preload])
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(fn, *it.args): it.key for it in todo}
            for fut in as_completed(futures):
                exc = fut.exception()
                done(futures[fut], None if exc else fut.result(), exc)
    return result


def _run_dask(fn, todo: list[SweepItem], scheduler: str, done) -> None:
    from distributed import Client
    from distributed import as_completed as dask_completed

    try:
        client = Client(scheduler, timeout="20s")
    except (ValueError, OSError, TimeoutError) as exc:  # not an address (ValueError), or nobody answers there
        raise InputError("--scheduler", f"cannot use the Dask scheduler {scheduler!r}: "
                                        f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
    with client:
        # one task per item, named by it; a worker that dies has its tasks re-run by the scheduler, and a
        # task that raises is retried twice before it counts as failed
        futures = {client.submit(fn, *it.args, key=f"vio-sweep-{it.key}-{os.getpid()}", retries=2): it.key
                   for it in todo}
        for fut in dask_completed(list(futures)):
            key = futures[fut]
            if fut.status == "finished":
                done(key, fut.result(), None)
            else:
                done(key, None, fut.exception() or RuntimeError(f"Dask task {fut.status}"))
