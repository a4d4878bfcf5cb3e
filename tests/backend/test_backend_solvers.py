"""The solvers behind one interface: the solvers are the modules of vio_cli/backend/solvers (the config
and the CLI take their names from there), and a solver written against base.Solver alone runs through
the one driver (backend.optimize) like the shipped ones."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import gtsam
import numpy as np
import pytest

from vio_cli.backend import solvers
from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.factors import B, V, X
from vio_cli.backend.graph import KeyframeState
from vio_cli.backend.optimize import optimize
from vio_cli.backend.solvers.base import FinalEstimate, KeyframeAdded, Solver, SolveStep
from vio_cli.backend.solvers.batch import BATCH_MAX_ITERATIONS, BATCH_RELATIVE_ERROR_TOL
from vio_cli.config import ConfigError, load_config
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import problem_from_simulation

SOLVERS_DIR = Path(solvers.__file__).parent


def test_solver_names_are_the_modules_and_the_config_and_cli_use_them():
    modules = {p.stem.replace("_", "-") for p in SOLVERS_DIR.glob("*.py") if p.stem not in ("__init__", "base")}
    assert set(solvers.solver_names()) == modules == {"isam2", "batch", "fixed-lag"}
    for name in solvers.solver_names():
        assert issubclass(solvers.solver_class(name), Solver)
    with pytest.raises(ConfigError, match="key 'solver' must be one of batch, fixed-lag, isam2"):
        load_config(OptimizeConfig, None, ["solver=dogleg"])
    from vio_cli.cli.commands.optimize import command

    option = next(p for p in command.params if p.name == "solver")
    assert tuple(option.type.choices) == solvers.solver_names()


class LevenbergMarquardtEveryKeyframe(Solver):
    """A solver written in a test against the interface alone: the whole graph re-solved by LM at every
    keyframe (what `batch` does with REOPTIMIZE_EVERY = 1, written independently)."""

    def __init__(self, cfg, graph):
        super().__init__(cfg, graph)
        self.factors, self.values = gtsam.NonlinearFactorGraph(), gtsam.Values()

    def add_keyframe(self, update):
        for slot in update.removed_slots:
            self.factors.remove(slot)
        first = self.factors.size()
        for f in update.factors:
            self.factors.push_back(f)
        self.values.insert(update.values)
        self.newest = update.index
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(BATCH_MAX_ITERATIONS)
        params.setRelativeErrorTol(BATCH_RELATIVE_ERROR_TOL)
        self.values = gtsam.LevenbergMarquardtOptimizer(self.factors, self.values, params).optimize()
        return KeyframeAdded(range(first, first + len(update.factors)), SolveStep(0.0, self.factors.nrFactors()))

    def estimate(self, i):
        v = self.values
        return KeyframeState(v.atPose3(X(i)), np.asarray(v.atVector(V(i))), v.atConstantBias(B(i)))

    def marginal(self, key):
        return gtsam.Marginals(self.factors, self.values).marginalCovariance(key)

    def finish(self):
        marginals = gtsam.Marginals(self.factors, self.values)
        n = self.newest + 1
        cov = np.array([marginals.marginalCovariance(X(i)) for i in range(n)])
        return FinalEstimate([self.estimate(i) for i in range(n)], lambda: cov, self.values)


def test_a_solver_written_against_the_interface_runs_through_the_driver(monkeypatch):
    cfg = SimulationConfig()
    ds = simulate_dataset(replace(cfg, trajectory=replace(cfg.trajectory, max_duration_s=6.0)), 2)
    problem = problem_from_simulation(ds)
    batch = optimize(problem, load_config(OptimizeConfig, None, ["solver=batch"]))
    monkeypatch.setattr("vio_cli.backend.optimize.solver_class", lambda name: LevenbergMarquardtEveryKeyframe)
    ours = optimize(problem, load_config(OptimizeConfig, None, ["solver=batch"]))
    assert len(ours.t_ns) == len(ds.keyframe_t_ns) == len(ours.timing_update_ms)
    np.testing.assert_allclose(ours.p, batch.p, atol=1e-9)
    np.testing.assert_allclose(ours.p_newest, batch.p_newest, atol=1e-9)
    np.testing.assert_allclose(ours.pose_cov, batch.pose_cov, rtol=1e-6, atol=1e-15)
    assert ours.stats["smart_factors"] == batch.stats["smart_factors"] > 0


def test_final_marginals_are_computed_once_and_only_when_read():
    """FinalEstimate.pose_cov: an estimate the final repair replaces is never written, so its marginals (a walk
    of the Bayes tree per keyframe) are not computed unless read, and once at most."""
    calls = []

    def pose_marginals():
        calls.append(1)
        return np.zeros((2, 6, 6))

    final = FinalEstimate([], pose_marginals, gtsam.Values())
    assert calls == []
    assert final.pose_cov.shape == (2, 6, 6) and final.pose_cov is final.pose_cov
    assert calls == [1]
