"""`vio run` with the back end beside the front end: while `track` runs, a second process takes each
keyframe as soon as its rows of tracks.csv are final (frontend.keyframe_rows), preintegrates its interval
and adds it to the back end (backend.optimize.Estimator), so that the two stages share the machine's
cores instead of taking turns.

The files are those of the stages run one after the other, byte for byte: at the end the process reads
the files the stages wrote (tracks.csv, preintegrated.npz) as `vio optimize` does (pipeline.optimize), and
keeps what it estimated only where they hold exactly what it was given, with the same first state;
otherwise (the front end dropped tracks at the end of the sequence it had streamed, a start that needs the
tracks, an error on the way) it estimates again from the files, as `vio optimize` would. Streaming is
used where the start does not need the tracks (init static, groundtruth, or auto choosing static: every
EuRoC recording starts still), with the default solver, and only on sequences long enough for the second
process's start (its imports, about a second of a core) to pay.
"""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import warnings
from dataclasses import dataclass, fields, replace
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.imu.config import ImuConfig
from vio_cli.pipeline.hooks import SILENT, Hooks

# frames below which the stages run one after the other (20 s at 20 Hz): a shorter sequence's back end
# takes about as long as the second process's start
STREAM_MIN_FRAMES = 400
STREAMED_INITS = ("static", "groundtruth")  # initialisers that need the IMU and ground truth only
STREAMED_SOLVERS = ("isam2",)  # solvers that add keyframes without knowing how many will come


def streams(cfg: OptimizeConfig, num_frames: int, bias_from_groundtruth: bool, is_folder: bool) -> bool:
    """Whether `vio run` streams keyframes into the back end (see the module's docstring)."""
    return (os.name == "posix" and num_frames >= STREAM_MIN_FRAMES and not bias_from_groundtruth and is_folder
            and cfg.solver in STREAMED_SOLVERS and (cfg.init == "auto" or cfg.init in STREAMED_INITS))


@dataclass(frozen=True)
class StreamJob:
    """What the back-end process needs (picklable)."""

    dataset: str
    out_dir: str
    imu_cfg: ImuConfig
    opt_cfg: OptimizeConfig


class StreamedBackend:
    """The front end's side: starts the back-end process, hands it the keyframes, collects its run. The
    process is `python -m vio_cli.pipeline.stream` with two pipes (not multiprocessing's spawn, which would
    run the caller's main script again in the child)."""

    def __init__(self, job: StreamJob):
        to_child, from_parent = os.pipe()
        from_child, to_parent = os.pipe()
        package_root = str(Path(__file__).resolve().parents[2])  # this vio_cli, installed or not
        path = os.pathsep.join(filter(None, (package_root, os.environ.get("PYTHONPATH"))))
        env = {**os.environ, "PYTHONPATH": path}
        command = [sys.executable, "-m", "vio_cli.pipeline.stream", str(to_child), str(to_parent)]
        self.process = subprocess.Popen(command, pass_fds=(to_child, to_parent), env=env, stdin=subprocess.DEVNULL)
        os.close(to_child)
        os.close(to_parent)
        self.send = Connection(from_parent, readable=False)
        self.receive = Connection(from_child, writable=False)
        self.send.send(job)

    def keyframe(self, t_ns: int, feature_id: np.ndarray, uv: np.ndarray) -> None:
        self.send.send(("keyframe", t_ns, feature_id, uv))

    def finish(self, preintegrated: Path, tracks: Path, hooks: Hooks = SILENT):
        """The back end's run (pipeline.optimize.OptimizeRun) once the stages before it wrote these files;
        its warnings through `hooks`, its error raised here as it was raised there. None where the process
        died without a word (killed, out of memory): the caller runs `vio optimize`'s library call itself."""
        try:
            self.send.send(("end", str(preintegrated), str(tracks)))
            kind, payload, said = self.receive.recv()
        except (EOFError, OSError):
            return None
        finally:
            self.close()
        for message in said:
            hooks.warn(message)
        if kind == "error":
            raise payload
        return payload

    def close(self) -> None:
        """Stop the process (after finish(), or where a stage before the back end failed)."""
        self.send.close()  # the process ends at the end of its input
        self.receive.close()
        try:
            self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


class StreamedEstimate:
    """The back-end process's estimator, fed keyframe by keyframe (None where the start needs more)."""

    def __init__(self, job: StreamJob):
        from vio_cli.geometry.rigid import gravity_vector
        from vio_cli.io.dataset import open_dataset

        self.job = job
        self.dataset = open_dataset(job.dataset)
        with warnings.catch_warnings():  # what the IMU file warns about is said by the stages that read it
            warnings.simplefilter("ignore")
            self.imu = self.dataset.imu()
        self.camera = self.dataset.camera_sensor()
        self.noise = job.imu_cfg.resolve(self.dataset.imu_sensor())
        self.gravity = gravity_vector(job.imu_cfg.gravity)
        self.keyframes: list[tuple[int, np.ndarray, np.ndarray]] = []
        self.pre = None
        self.initial = None
        self.estimator = None
        self.given_up: str | None = None  # why the run is estimated again from the files

    def add(self, t_ns: int, feature_id: np.ndarray, uv: np.ndarray) -> None:
        from vio_cli.data import Tracks
        from vio_cli.io.tracks import as_written

        if self.given_up is not None:
            return
        rows = as_written(Tracks(np.full(len(feature_id), t_ns, np.int64), np.asarray(feature_id, np.int64), uv))
        self.keyframes.append((t_ns, rows.feature_id, rows.uv))
        try:
            self._add()
        except Exception as exc:  # estimated again from the files, where it is raised as `vio optimize` does
            self.given_up, self.estimator = f"{type(exc).__name__}: {exc}", None

    def _add(self) -> None:
        from vio_cli.backend.init import initial_state
        from vio_cli.backend.init.auto import choose
        from vio_cli.backend.init.context import InitContext
        from vio_cli.backend.optimize import Estimator
        from vio_cli.backend.problem import BackendProblem
        from vio_cli.imu.preintegration import preintegrate_intervals

        cfg, n = self.job.opt_cfg, len(self.keyframes)
        t_ns = self.keyframes[-1][0]
        if n == 1:
            method = choose(self.imu, t_ns, cfg.static_init).method if cfg.init == "auto" else cfg.init
            if method not in STREAMED_INITS:
                self.given_up = f"the start ({method}) needs the tracks"
                return
            self.initial = initial_state(InitContext(dataset=self.dataset, t_ns=t_ns, pre=None, tracks=None,
                                                     camera=self.camera, cfg=cfg, imu=self.imu))
            return
        t_prev = self.keyframes[-2][0]
        interval = preintegrate_intervals(self.imu, [t_prev], [t_ns], np.zeros(3), np.zeros(3), self.noise,
                                          self.gravity)
        self.pre = interval if self.pre is None else concatenate_intervals(self.pre, interval)
        if n == 2:
            problem = BackendProblem(pre=self.pre, tracks=_rows(self.keyframes), camera=self.camera,
                                     noise=self.noise, initial=self.initial, imu=self.imu)
            self.estimator = Estimator(problem, cfg)
            self.estimator.add_keyframe(0)
        else:
            self.estimator.graph.extend(self.pre, *self.keyframes[-1][1:])
        self.estimator.add_keyframe(n - 1)

    def result_for(self, problem):
        """The estimate of `problem` (read from the files) where it is what was streamed, else None."""
        if self.estimator is None:
            self.given_up = self.given_up or "fewer than two keyframes were streamed"
            return None
        differs = [what for what, same in (
            ("tracks.csv", _same_arrays(problem.tracks, _rows(self.keyframes))),
            ("the preintegrated intervals", _same_arrays(problem.pre, self.pre)),
            ("the first state", _same_state(problem.initial, self.initial) and problem.initial.start_keyframe == 0))
            if not same]
        if differs:
            self.given_up = f"{' and '.join(differs)} differ from what was streamed"
            return None
        return self.estimator.result()


def concatenate_intervals(a, b):
    """Preintegrated intervals `a` then `b` (gravity and noise: a's)."""
    from vio_cli.data import Preintegrated

    return Preintegrated(**{f.name: getattr(a, f.name) if f.name in Preintegrated.SHARED else
                            np.concatenate([getattr(a, f.name), getattr(b, f.name)]) for f in fields(a)})


def _rows(keyframes):
    from vio_cli.data import Tracks

    return Tracks(t_ns=np.concatenate([np.full(len(ids), t, np.int64) for t, ids, _ in keyframes]),
                  feature_id=np.concatenate([ids for _, ids, _ in keyframes]).astype(np.int64),
                  uv=np.vstack([uv for _, _, uv in keyframes]))


def _same_arrays(a, b) -> bool:
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if not (np.shape(x) == np.shape(y) and np.array_equal(x, y)):
            return False
    return True


def _same_state(a, b) -> bool:
    """Equal initial states, but for how long each took to compute."""
    a, b = replace(a, seconds=0.0), replace(b, seconds=0.0)
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if x is None or y is None or not (np.shape(x) == np.shape(y) and np.array_equal(x, y)):
                return False
        elif x != y:
            return False
    return True


def warm_up() -> None:
    """What the first keyframes would otherwise wait for, done while the parent starts its front end (its
    imports, the gyro's integration: one core busy, the other free): the back end's imports (gtsam) and
    numba's first dispatch, which loads its typing registries once per process (about a third of a second
    of a core, whichever kernel comes first)."""
    import vio_cli.pipeline.optimize  # noqa: F401
    from vio_cli.geometry import so3

    so3.exp(np.zeros(3))


def serve(receive: Connection, send: Connection) -> None:
    """The back-end process: the job, keyframes in, and at the end (the files written) `vio optimize`'s run
    out."""
    gc.disable()  # as backend.optimize pauses it: the graph's callbacks make full collections slow
    said: list[str] = []  # the back end's warning lines, for the parent to say
    try:
        warm_up()
        job = receive.recv()
        stream = StreamedEstimate(job)
        while True:
            try:
                message = receive.recv()
            except EOFError:
                return  # the parent stopped: a stage before this one failed
            if message[0] == "keyframe":
                stream.add(*message[1:])
                continue
            from vio_cli.pipeline.optimize import run_optimize

            _, preintegrated, tracks = message
            run = run_optimize(job.dataset, preintegrated, tracks, job.out_dir, job.opt_cfg,
                               hooks=Hooks(warn=said.append), streamed=stream)
            send.send(("run", run, said))
            return
    except BaseException as exc:  # noqa: BLE001 (handed to the parent, raised there)
        try:
            send.send(("error", exc, said))
        except Exception:  # an exception that does not pickle: its message
            send.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}"), said))


if __name__ == "__main__":
    serve(Connection(int(sys.argv[1]), writable=False), Connection(int(sys.argv[2]), readable=False))
    # everything is written and sent: skip the interpreter's teardown, which frees the graph object by object
    # (half a second on the MH_03 render of bench_end_to_end.py, with the parent waiting for this exit)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)
