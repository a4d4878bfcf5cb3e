"""vision.rejoin_at_end: the final estimate gives a feature seen again under its id after a gap (a loop) one
vision factor of all its observations, where that factor triangulates; tracks whose ids never come back
(a KLT front end's: Tracks.split_at_gaps) get the same estimate as without it, bit for bit, and an id a
front end gave to two landmarks keeps its online factors.

The paper's simulated circle cut to 40 s (100 keyframes, two laps): its landmarks come back a lap later
under their ids. Measured: final ATE 0.107 m without, 0.028 m with (187 features joined, 3 Gauss-Newton
steps), the second lap's position marginals 0.14x (median); benchmarks/bench_vs_gtsam.py has the streams
of real motion."""

from __future__ import annotations

from dataclasses import replace

import gtsam
import numpy as np
import pytest
import yaml

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.optimize import Estimator, optimize
from vio_cli.backend.solvers.isam2 import REJOINED_MAX_STEPS
from vio_cli.config import load_config
from vio_cli.data import Tracks
from vio_cli.simulation.config import SimulationConfig
from vio_cli.simulation.dataset import simulate_dataset
from vio_cli.studies.simulated_backend import accuracy, problem_from_simulation

WITHOUT = ["vision.rejoin_at_end=false"]


@pytest.fixture(scope="module")
def circle40():
    ds = simulate_dataset(load_config(SimulationConfig, None, ["trajectory.max_duration_s=40"]), 0)
    problem = problem_from_simulation(ds)
    without = load_config(OptimizeConfig, None, WITHOUT)
    return problem, ds, optimize(problem, OptimizeConfig()), optimize(problem, without)


def test_loops_closed_at_the_end_lower_the_final_error(circle40):
    _, ds, joined, online = circle40
    a, b = accuracy(joined, ds), accuracy(online, ds)
    assert joined.stats["rejoined_tracks"] > 100 and online.stats["rejoined_tracks"] == 0
    assert a["trans_rmse_m"] < 0.5 * b["trans_rmse_m"]  # measured 0.028 against 0.107 m
    assert a["rot_rmse_deg"] <= b["rot_rmse_deg"]
    # Gauss-Newton to convergence: more than the one step without loops, fewer than the cap
    assert online.stats["final_steps"] == 1 and 2 <= joined.stats["final_steps"] < REJOINED_MAX_STEPS
    # the online estimate is the same: only the final pass changes
    np.testing.assert_array_equal(joined.p_newest, online.p_newest)


def test_smoothed_marginals_of_the_loops(circle40):
    """The final marginals come from the joint marginals of the poses (the graph with its loops); they
    are covariances, and the loops' information makes them smaller than without."""
    _, _, joined, online = circle40
    cov = joined.pose_cov
    assert np.all(np.isfinite(cov))
    np.testing.assert_allclose(cov, np.transpose(cov, (0, 2, 1)), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    trace = np.trace(cov[:, 3:, 3:], axis1=1, axis2=2)
    trace_online = np.trace(online.pose_cov[:, 3:, 3:], axis1=1, axis2=2)
    assert np.median(trace[50:] / trace_online[50:]) < 0.5  # the second lap, tied to the first


def test_tracks_whose_ids_never_return_are_left_as_they_are(circle40):
    """A front end's ids (a new one after each gap): nothing returns, the estimate is that without."""
    problem, _, _, _ = circle40
    gap = OptimizeConfig().vision.max_track_gap
    front_end = replace(problem, tracks=problem.tracks.split_at_gaps(gap))
    a = optimize(front_end, OptimizeConfig())
    b = optimize(front_end, load_config(OptimizeConfig, None, WITHOUT))
    assert a.stats["rejoined_tracks"] == 0
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.pose_cov, b.pose_cov)


def test_an_id_given_to_two_landmarks_keeps_its_online_factors(circle40):
    """A front end that recycles ids: features seen in the first 10 keyframes only lend their ids to
    features seen from keyframe 40 on only. Their joined factors do not triangulate (two points, far
    beyond the outlier threshold), so they stay apart; the true returns are still joined."""
    problem, ds, joined, _ = circle40
    trk = problem.tracks
    k = np.searchsorted(np.unique(trk.t_ns), trk.t_ns)
    ids = np.unique(trk.feature_id)
    first = np.array([k[trk.feature_id == f].min() for f in ids])
    last = np.array([k[trk.feature_id == f].max() for f in ids])
    early, late = ids[last < 10], ids[first >= 40]
    count = min(len(early), len(late), 20)
    assert count >= 10
    relabel = dict(zip(late[:count].tolist(), early[:count].tolist()))
    new_ids = np.array([relabel.get(f, f) for f in trk.feature_id.tolist()])
    recycled = replace(problem, tracks=Tracks(trk.t_ns, new_ids, trk.uv, trk.camera_id))
    est = Estimator(recycled, OptimizeConfig())
    for i in range(est.graph.num_keyframes):
        est.add_keyframe(i)
    res = est.result()
    assert set(relabel.values()) <= set(est.graph.returning_features())
    assert not set(relabel.values()) & est.graph.rejoined  # refused: each keeps its two tracks' factors
    assert len(est.graph.rejoined) > 100  # the true returns are joined
    assert accuracy(res, ds)["trans_rmse_m"] < 1.5 * accuracy(joined, ds)["trans_rmse_m"]


def test_dense_marginals_are_the_joint_ones(circle40, monkeypatch):
    """The ways to the final marginals of a graph with loops agree: the dense Schur complement (up to
    DENSE_MARGINALS_MAX_KEYFRAMES keyframes), GTSAM's joint marginals a chunk of poses at a time (beyond),
    and iSAM2's own, pose by pose."""
    from vio_cli.backend.optimize import _final_values
    from vio_cli.backend.solvers import isam2

    problem, _, _, _ = circle40
    est = Estimator(problem, OptimizeConfig())
    for i in range(est.graph.num_keyframes):
        est.add_keyframe(i)
    final = est.solver.finish()
    graph, values, n = est.solver._graph()[0], _final_values(final.states), len(final.states)
    dense = isam2._pose_marginals_jointly(graph, values, n)
    monkeypatch.setattr(isam2, "DENSE_MARGINALS_MAX_KEYFRAMES", 0)
    chunked = isam2._pose_marginals_jointly(graph, values, n)
    scale = np.abs(dense).max()
    np.testing.assert_allclose(dense, chunked, rtol=1e-6, atol=1e-6 * scale)
    np.testing.assert_allclose(dense, final.pose_cov, rtol=1e-6, atol=1e-6 * scale)
    at_values = gtsam.ISAM2()  # one batch elimination of the graph linearised at `values`
    at_values.update(graph, values)
    k = n // 2
    np.testing.assert_allclose(dense[k], at_values.marginalCovariance(isam2.X(k)), rtol=1e-6, atol=1e-6 * scale)


def test_vio_optimize_says_how_many_features_it_joined(tmp_path):
    """`vio optimize` on 25 s of the circle (its first landmarks come back after 20 s): run.yaml counts the
    joined features and the summary line says so; with the key off, neither."""
    from click.testing import CliRunner
    from support import write_optimize_inputs

    from vio_cli.cli.main import cli

    data, pre, tracks, _ = write_optimize_inputs(tmp_path, 25.0, 0)
    counts = {}
    for name, extra in (("with", []), ("without", ["--set", "vision.rejoin_at_end=false"])):
        out = tmp_path / name
        res = CliRunner().invoke(cli, ["optimize", str(data), "--preintegrated", str(pre), "--tracks", str(tracks),
                                       "--init", "groundtruth", "-o", str(out), *extra])
        assert res.exit_code == 0, res.output
        counts[name] = yaml.safe_load((out / "run.yaml").read_text())["rejoined_tracks"]
        assert ("features seen again joined in the final estimate" in " ".join(res.output.split())) == (name == "with")
    assert counts["with"] > 0 and counts["without"] == 0
