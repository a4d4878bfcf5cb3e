"""`--solver isam2` (default): full smoothing, one iSAM2 update per keyframe (Sec. VIII-B, Fig. 16),
plus EXTRA_ITERATIONS (solvers/base.py) further updates without new factors. Only the newest state is read
after each update (for the next prediction); the full estimate and its marginals are computed once,
at the end."""

from __future__ import annotations

import time
from dataclasses import replace

import gtsam
import numpy as np

from vio_cli.backend.config import RelinearizeThresholds
from vio_cli.backend.factors import B, V, X
from vio_cli.backend.graph import KeyframeFactors, KeyframeState
from vio_cli.backend.solvers.base import (
    EXTRA_ITERATIONS,
    FinalEstimate,
    KeyframeAdded,
    Solver,
    SolveStep,
    graph_of,
    isam2_params,
    levenberg_marquardt,
)

# Gauss-Newton steps of a repair that is not `whole`
REPAIR_STEPS = 3
# for this long after the first keyframe every moving update is followed by a relinearising one (as
# isam2.relinearize_when_moved does after an update that moved the new keyframe): the initial state, above
# all a visual-inertial one (scale, gravity and velocity from the first seconds), is a poor linearisation
# point for the states the first updates move, and relinearize_skip would leave them there for 10 updates
SETTLING_S = 3.0
# Levenberg-Marquardt iterations of a whole repair (the graph re-solved from the current estimate): it
# starts near the solution, so a few steps suffice and a repair stays cheap
REPAIR_ITERATIONS = 10
# ... and its stop: the smart factors re-triangulate their landmarks at each evaluation of the error, which
# makes the cost noisy at about 1e-5 of itself near the optimum. Below that, every further step is refused
# until lambda reaches its upper bound: on the MH_03 fisheye render of bench_end_to_end.py, 14 of the final
# repair's 16 trials (each a linearisation and elimination of the whole graph; 1.5 of its 1.8 s), to move
# the estimate by 1 micrometre
REPAIR_RELATIVE_ERROR_TOL = 1e-4
# the final pass after vision.rejoin_at_end closed loops: Gauss-Newton steps over the whole graph until a
# step moves no keyframe by more than REJOINED_CONVERGED_M, at most REJOINED_MAX_STEPS. A loop moves the
# estimate beyond one step's linear regime (the paper circle: 108, 86, 6, 1, 0.1 mm; the MH_03 and V1_02
# streams of benchmarks/bench_vs_gtsam.py: 2-3 steps). Not Levenberg-Marquardt: the smart factors'
# re-triangulation makes the cost noisy near the optimum (REPAIR_RELATIVE_ERROR_TOL) and on the circle LM
# stalled at the online estimate's ATE (0.157 % against Gauss-Newton's 0.031 %)
REJOINED_CONVERGED_M = 1e-3
REJOINED_MAX_STEPS = 8
# ... and the final marginals of such a graph: a loop makes the Bayes tree's top cliques span it, and
# each pose's own marginal walks them (MH_03 semi-real from 17 s: 15 s for 300 poses against 0.23 s
# without the loops). Up to DENSE_MARGINALS_MAX_KEYFRAMES keyframes the information matrix is dense
# enough to invert as one (the velocities and biases eliminated first, then the poses' Schur complement:
# 0.8-1.1 s on 301 keyframes with 258 or 771 loops, MH_03 semi-real and V1_02 simulated, equal to
# GTSAM's to 1e-10); beyond (its memory grows as the square, 290 MB at 400 keyframes) the joint
# marginals of JOINT_MARGINAL_POSES poses at a time (1.7-2.2 and 5.3-5.8 s there)
DENSE_MARGINALS_MAX_KEYFRAMES = 400
JOINT_MARGINAL_POSES = 100
# rounds of rejoining: a returning feature that does not triangulate at the online estimate (the drift
# before the loop beyond the outlier threshold) is tested again at the estimate the loops closed so far
# gave (one Gauss-Newton step on), and so on while more than REJOIN_AGAIN_SHARE of the returning features
# are left out. Measured with a converged solve per round: on the paper circle 48 of 689 at the online
# estimate (final ATE 0.054 %), the other 641 at the first round's (0.032 %); V1_02 simulated 614 of 772,
# then 156 more, 2 left
REJOIN_ROUNDS = 3
REJOIN_AGAIN_SHARE = 0.05


def local_map_ordering(i: int, span: int) -> gtsam.KeyGroupMap:
    """ISAM2UpdateParams.constrainedKeys for keyframe i with a local map (vision.max_track_span =
    span > 0): the re-eliminated variables in coarse time order, those older than the span first
    (group 0, the default of unlisted keys), then the older half of the span, the newer half, the
    new state last. iSAM2's own constraint (only the keys of new and removed factors last, the rest
    free for CCOLAMD) lets a recent variable that is re-eliminated but not observed sink below older
    ones, and the next update observing it re-eliminates those too, so the update time would grow
    along the trajectory (benchmarks/bench_optimize.py). iSAM2 drops the keys it does not
    re-eliminate from these groups."""
    groups = gtsam.KeyGroupMap()
    for k in range(max(0, i - span), i + 1):
        group = 3 if k == i else 2 if 2 * (i - k) < span else 1
        for key in (X(k), V(k), B(k)):
            groups.insert2(key, group)
    return groups


class Isam2Solver(Solver):
    def __init__(self, cfg, graph):
        super().__init__(cfg, graph)
        self.isam = gtsam.ISAM2(isam2_params(cfg))
        self.final_start: gtsam.Values | None = None  # the final repair's result, where the final pass starts
        self.num_factors = 0
        self._latest: KeyframeState | None = None
        # variables re-eliminated / relinearised per update (the cost drivers), time to read the newest
        self.reeliminated, self.relinearized, self.estimate_ms = [], [], []
        self.relinearized_when_moved = 0  # updates followed by a relinearising one (isam2.relinearize_when_moved)
        self.frozen = gtsam.KeyList()  # keys of the keyframes behind the relinearisation window
        self.num_frozen = 0  # keyframes in self.frozen
        self.by_slot: dict[int, object] = {}  # the factors in iSAM2, by slot (to rebuild it)
        self.fell_back_to_qr_at: int | None = None  # keyframe where CHOLESKY met an indeterminate system
        self.rejoined: bool | None = None  # the final estimate's loops closed (vision.rejoin_at_end): None: not yet
        self.final_steps = 0  # Gauss-Newton steps of the final pass

    def add_keyframe(self, update: KeyframeFactors) -> KeyframeAdded:
        i = update.index
        params = gtsam.ISAM2UpdateParams()
        if update.grown:
            affected: dict[int, set] = {}
            for slot, key in update.grown:
                affected.setdefault(slot, set()).add(key)
            params.newAffectedKeys = affected
        if update.removed_slots:
            params.removeFactorIndices = update.removed_slots
        span = self.cfg.vision.max_track_span
        if span > 0 and i > 0:
            params.constrainedKeys = local_map_ordering(i, span)
        window_s = self.cfg.isam2.relinearize_window_s
        if window_s > 0:
            kf_t = self.graph.keyframe_times
            while kf_t[i] - kf_t[self.num_frozen] > window_s * 1e9:
                for key in (X(self.num_frozen), V(self.num_frozen), B(self.num_frozen)):
                    self.frozen.push_back(key)
                self.num_frozen += 1
            if self.num_frozen:
                params.noRelinKeys = self.frozen
        graph = graph_of(update.factors)
        t0 = time.perf_counter()
        renumbered = None
        try:
            result = self.isam.update(graph, update.values, params)
            slots = list(result.getNewFactorsIndices())
            for slot in update.removed_slots:
                del self.by_slot[slot]
        except RuntimeError as exc:
            if self.cfg.isam2.factorization != "CHOLESKY" or "ndetermina" not in str(exc):
                raise
            result, slots, renumbered = self._refactor_with_qr(update)
        self.by_slot.update(zip(slots, update.factors))
        for _ in range(EXTRA_ITERATIONS):
            self.isam.update()
        t1 = time.perf_counter()
        self._latest = self._estimate(i)
        # (a still keyframe's states stay where its no-motion factors hold them: nothing to relinearise)
        settling = (not update.no_motion
                    and self.graph.keyframe_times[i] - self.graph.keyframe_times[0] < SETTLING_S * 1e9)
        if self.cfg.isam2.relinearize_when_moved and (settling or self._moved_beyond_thresholds(update.values, i)):
            extra = gtsam.ISAM2UpdateParams()
            extra.force_relinearize = True
            if span > 0 and i > 0:  # the same elimination order as the update's (local_map_ordering)
                extra.constrainedKeys = local_map_ordering(i, span)
            if self.num_frozen:
                extra.noRelinKeys = self.frozen
            self.isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), extra)
            self._latest = self._estimate(i)
            self.relinearized_when_moved += 1
        t2 = time.perf_counter()
        self.newest = i
        self.estimate_ms.append((t2 - t1) * 1e3)
        self.reeliminated.append(result.getVariablesReeliminated())
        self.relinearized.append(result.getVariablesRelinearized())
        self.num_factors += len(update.factors) - len(update.removed_slots)
        return KeyframeAdded(slots, SolveStep((t2 - t0) * 1e3, self.num_factors), renumbered)

    def _refactor_with_qr(self, update: KeyframeFactors):
        """CHOLESKY met an indeterminate system: the information of a real IMU's tiny noise densities
        and bias walks spans many orders of magnitude, and Cholesky squares the condition number. Go on
        with QR from here: a fresh iSAM2 given every factor (the update's included) at the linearisation
        point. Returns its result, the slots of the update's factors and old slot -> new of the others.
        HESSIAN vision factors are made again in JACOBIAN_SVD form (the same cost, eq. 55 and 83): QR cannot
        eliminate their singular Schur complements."""
        self.cfg = replace(self.cfg, isam2=replace(self.cfg.isam2, factorization="QR"))
        self.fell_back_to_qr_at = update.index
        if self.cfg.vision.linearization_mode == "HESSIAN":
            self.cfg = replace(self.cfg, vision=replace(self.cfg.vision, linearization_mode="JACOBIAN_SVD"))
            copies = self.graph.remake_vision_factors("JACOBIAN_SVD")
            self.by_slot = {s: copies.get(id(f), f) for s, f in self.by_slot.items()}
            update.factors[:] = [copies.get(id(f), f) for f in update.factors]
        for slot in update.removed_slots:
            self.by_slot.pop(slot, None)
        graph, mapping = self._graph()
        first = graph.size()
        for f in update.factors:
            graph.push_back(f)
        values = self.isam.getLinearizationPoint()
        if not values.exists(X(update.index)):  # the failed update had not inserted its variables yet
            values.insert(update.values)
        self.isam = gtsam.ISAM2(isam2_params(self.cfg))
        self.by_slot = {mapping[s]: f for s, f in self.by_slot.items()}
        result = self.isam.update(graph, values)
        return result, list(range(first, first + len(update.factors))), mapping

    def estimate(self, i: int) -> KeyframeState:
        return self._latest if i == self.newest else self._estimate(i)

    def _moved_beyond_thresholds(self, linearized: gtsam.Values, i: int) -> bool:
        """Whether the update moved the new keyframe's estimate from its linearisation point (its
        prediction) by more than a relinearisation threshold."""
        thr = self.cfg.isam2.relinearize_threshold
        est = self._latest
        pose = linearized.atPose3(X(i)).between(est.pose)
        return (np.linalg.norm(gtsam.Rot3.Logmap(pose.rotation())) > thr.rotation
                or np.linalg.norm(pose.translation()) > thr.position
                or np.linalg.norm(est.velocity - linearized.atVector(V(i))) > thr.velocity)

    repairs = True

    def _graph(self, skip=frozenset()) -> tuple[gtsam.NonlinearFactorGraph, dict[int, int]]:
        """iSAM2's factors as one graph in slot order (those at `skip` left out), and the index of each
        in it (old slot -> new)."""
        graph, mapping = gtsam.NonlinearFactorGraph(), {}
        for k in sorted(self.by_slot):
            if k not in skip:
                mapping[k] = graph.size()
                graph.push_back(self.by_slot[k])
        return graph, mapping

    def pose(self, i: int) -> gtsam.Pose3:
        return self._latest.pose if i == self.newest else self.isam.calculateEstimatePose3(X(i))

    def repair(self, remove_slots, whole: bool, start: gtsam.Values | None = None) -> dict[int, int] | None:
        """Not `whole`: remove the factors and take REPAIR_STEPS updates that check the variables of the
        relinearisation window for relinearisation, i.e. Gauss-Newton steps relinearising what moved
        beyond the thresholds, at about the cost of as many updates. `whole`: Levenberg-Marquardt
        over the whole graph from iSAM2's estimate (a Gauss-Newton step from a run-away estimate can
        overshoot; LM's damping does not), then a fresh iSAM2 given the graph at LM's result: one batch
        elimination, every factor linearised there. The new iSAM2 numbers the factors in order, so old
        slot -> new is the position in the rebuilt graph. With `start` (the final repair) the final pass
        of finish() is that fresh iSAM2."""
        if not whole:
            for step in range(REPAIR_STEPS):
                params = gtsam.ISAM2UpdateParams()
                params.force_relinearize = True
                if self.num_frozen:
                    params.noRelinKeys = self.frozen
                if step == 0 and remove_slots:
                    params.removeFactorIndices = list(remove_slots)
                self.isam.update(gtsam.NonlinearFactorGraph(), gtsam.Values(), params)
            self.num_factors -= len(remove_slots)
            for slot in remove_slots:
                del self.by_slot[slot]
            self._latest = self._estimate(self.newest)
            return None
        graph, mapping = self._graph(frozenset(remove_slots))
        self.by_slot = {mapping[s]: f for s, f in self.by_slot.items() if s in mapping}
        self.num_factors = graph.size()
        values = levenberg_marquardt(graph, self.isam.calculateEstimate() if start is None else start,
                                     REPAIR_ITERATIONS, REPAIR_RELATIVE_ERROR_TOL)
        if start is not None and self.cfg.isam2.final_relinearizations > 0:
            # the final repair: finish() follows, and its final pass linearises the whole graph at LM's result
            # (a fresh iSAM2 here would be one batch elimination more: 0.13 s on the MH_03 fisheye render)
            self.isam, self.final_start = None, values
            self._latest = KeyframeState.from_values(values, self.newest)
            return mapping
        self.isam = gtsam.ISAM2(isam2_params(self.cfg))
        self.isam.update(graph, values)
        self._latest = self._estimate(self.newest)
        return mapping

    def _estimate(self, i: int) -> KeyframeState:
        """The estimate of keyframe i only: calculateEstimate() of everything back-substitutes the
        whole trajectory and would make each step O(N)."""
        isam = self.isam
        return KeyframeState(isam.calculateEstimatePose3(X(i)), np.asarray(isam.calculateEstimateVector(V(i))),
                             isam.calculateEstimateConstantBias(B(i)))

    def marginal(self, key: int) -> np.ndarray:
        return self.isam.marginalCovariance(key)

    def finish(self) -> FinalEstimate:
        n = self.newest + 1
        t0 = time.perf_counter()
        self.final_steps = 0
        if self.rejoined is None:
            # (the whole estimate to test the joined factors at: only where a feature does come back, not on a
            # front end's tracks, whose ids never do)
            self.rejoined = (self.cfg.vision.rejoin_at_end and bool(self.graph.returning_features())
                             and self._rejoin(self.isam.calculateEstimate()))
            if self.rejoined:
                isam = self._rejoined_final_pass()
            else:
                isam = self._relinearized() if self.cfg.isam2.final_relinearizations > 0 else self.isam
        else:  # again, after the final repair (its loops closed before, if any)
            isam = (self._relinearized(converge=self.rejoined)
                    if self.cfg.isam2.final_relinearizations > 0 or self.rejoined else self.isam)
        est = isam.calculateEstimate()
        final_ms = (time.perf_counter() - t0) * 1e3
        written = self.cfg.output.smoothed_covariance

        def pose_marginals() -> np.ndarray:
            # the final marginals are for covariance_smoothed.csv alone, and each costs a walk of the Bayes tree
            # (a sixth of the whole optimize on 40 s of 5 Hz keyframes): only when it is written
            if not written:
                return np.full((n, 6, 6), np.nan)
            if self.rejoined:
                joint = _pose_marginals_jointly(self._graph()[0], est, n)
                if joint is not None:
                    return joint
            return np.array([isam.marginalCovariance(X(i)) for i in range(n)])

        states = [KeyframeState.from_values(est, i) for i in range(n)]
        return FinalEstimate(states, pose_marginals, est, stats=dict(variables_reeliminated=np.array(self.reeliminated),
                                                          variables_relinearized=np.array(self.relinearized),
                                                          estimate_ms=np.array(self.estimate_ms),
                                                          relinearized_when_moved=self.relinearized_when_moved,
                                                          fell_back_to_qr_at=self.fell_back_to_qr_at,
                                                          rejoined_tracks=len(self.graph.rejoined),
                                                          final_steps=self.final_steps,
                                                          final_estimate_ms=final_ms))

    def _rejoin(self, start: gtsam.Values) -> bool:
        """vision.rejoin_at_end: the returning features' factors in place of their tracks' (GraphBuilder.
        rejoin_returning, tested at `start`), in the graph of the final pass, which starts there; whether any
        was."""
        removed, added = self.graph.rejoin_returning(start)
        if not added:
            return False
        gone = {id(f) for f in removed}
        self.by_slot = {s: f for s, f in self.by_slot.items() if id(f) not in gone}
        first = max(self.by_slot, default=-1) + 1  # (slots only order the rebuilt graph: _graph)
        self.by_slot.update(zip(range(first, first + len(added)), added))
        self.num_factors = len(self.by_slot)
        self.final_start = start
        return True

    def _rejoined_final_pass(self) -> gtsam.ISAM2:
        """The final pass after _rejoin closed loops: one Gauss-Newton step, the returning features left
        out tested again at its result while more than REJOIN_AGAIN_SHARE of them are (the first step takes
        most of a loop's correction: 108 of the paper circle's 200 mm), each round a fresh batch, then steps
        until converged (REJOINED_CONVERGED_M)."""
        batch = self._relinearized(converge=False)
        for _ in range(REJOIN_ROUNDS - 1):
            rejoined, refused = len(self.graph.rejoined), self.graph.num_refused
            if refused <= REJOIN_AGAIN_SHARE * (rejoined + refused) or not self._rejoin(batch.calculateEstimate()):
                break
            batch = self._relinearized(converge=False)
        self._converge(batch)
        return batch

    def _relinearized(self, converge: bool = False) -> gtsam.ISAM2:
        """isam2.final_relinearizations Gauss-Newton steps (at least one) over iSAM2's whole graph from its
        estimate (or the final repair's, or _rejoin's start), every factor relinearised: a fresh iSAM2 (the
        configured factorization, threshold 0) given the whole graph at once is one batch elimination. Its
        marginals are those of the last step's linearisation point. `converge`: steps until converged
        (_converge)."""
        graph, _ = self._graph()
        params = isam2_params(self.cfg, RelinearizeThresholds(0.0, 0.0, 0.0, 0.0, 0.0))
        params.relinearizeSkip = 1
        params.setOptimizationParams(gtsam.ISAM2GaussNewtonParams(0.0))  # back-substitute everything
        batch = gtsam.ISAM2(params)
        batch.update(graph, self.isam.calculateEstimate() if self.final_start is None else self.final_start)
        self.final_steps += 1
        for _ in range(self.cfg.isam2.final_relinearizations - 1):
            batch.update()
            self.final_steps += 1
        if converge:
            self._converge(batch)
        return batch

    def _converge(self, batch: gtsam.ISAM2) -> None:
        """Gauss-Newton steps of `batch` until one moves no keyframe by more than REJOINED_CONVERGED_M, the
        final pass at most REJOINED_MAX_STEPS."""
        positions = gtsam.utilities.extractPose3(batch.calculateEstimate())[:, 9:]
        while self.final_steps < REJOINED_MAX_STEPS:
            batch.update()
            self.final_steps += 1
            moved = gtsam.utilities.extractPose3(batch.calculateEstimate())[:, 9:]
            if np.abs(moved - positions).max() <= REJOINED_CONVERGED_M:
                break
            positions = moved


def _pose_marginals_jointly(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, n: int) -> np.ndarray | None:
    """The marginal covariances of poses X(0..n-1) at `values` (tangent [rotation, translation], as
    ISAM2.marginalCovariance): dense up to DENSE_MARGINALS_MAX_KEYFRAMES, else JOINT_MARGINAL_POSES at a time
    (a batch Cholesky elimination of `graph`); None where Cholesky meets an indeterminate system (iSAM2 went
    on with QR: its own marginals, pose by pose, then)."""
    if n <= DENSE_MARGINALS_MAX_KEYFRAMES:
        return _pose_marginals_dense(graph, values, n)
    try:
        marginals = gtsam.Marginals(graph, values)
        out = []
        for first in range(0, n, JOINT_MARGINAL_POSES):
            keys = [X(k) for k in range(first, min(n, first + JOINT_MARGINAL_POSES))]
            joint = marginals.jointMarginalCovariance(gtsam.KeyVector(keys))
            out += [joint.at(key, key) for key in keys]
        return np.array(out)
    except RuntimeError:
        return None


def _pose_marginals_dense(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, n: int) -> np.ndarray | None:
    """_pose_marginals_jointly from the dense information matrix H = J^T J at `values`, ordered [V, B | X]:
    the poses' marginal information is the Schur complement S = H_XX - H_XV H_VV^-1 H_VX (V: the velocities
    and biases), their covariance S^-1, of which the 6x6 blocks on the diagonal. Only the IMU and bias
    random-walk factors (and priors) touch V, each keyframe's and the next's, so H_VV is banded (VELOCITY_BIAS_BAND)
    and H_VX sparse: S costs about what its own Cholesky does."""
    from threadpoolctl import threadpool_limits

    # one BLAS thread: a threaded BLAS sums in an order that depends on its thread count, and the file must
    # come out the same bit for bit wherever it runs (a Dask worker has one: tests/pipeline/test_sweep.py)
    with threadpool_limits(limits=1, user_api="blas"):
        return _pose_marginals_dense_blas(graph, values, n)


# the lower bandwidth of H_VV ordered [V(0), B(0), V(1), B(1), ...]: an IMU factor ties V(k), B(k) to V(k+1),
# a bias walk B(k) to B(k+1): 9 + 8 entries below the diagonal
VELOCITY_BIAS_BAND = 17


def _velocities_and_biases_chained(graph: gtsam.NonlinearFactorGraph) -> bool:
    """Whether every factor on a velocity or bias holds keyframes k and k+1 at most (the IMU, bias
    random-walk, prior and no-motion factors): the structure _pose_marginals_dense_blas relies on."""
    chained = {ord("v"), ord("b")}
    for i in range(graph.size()):
        symbols = [gtsam.Symbol(key) for key in graph.at(i).keys()]
        if any(sym.chr() in chained for sym in symbols):
            indices = [sym.index() for sym in symbols]
            if max(indices) - min(indices) > 1:
                return False
    return True


def _pose_marginals_dense_blas(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, n: int) -> np.ndarray | None:
    """_pose_marginals_dense's computation, at whatever BLAS threads it is given."""
    import scipy.linalg

    if not _velocities_and_biases_chained(graph):
        return None
    order = gtsam.Ordering()
    for k in range(n):
        order.push_back(V(k))
        order.push_back(B(k))
    for k in range(n):
        order.push_back(X(k))
    H, _ = graph.linearize(values).hessian(order)
    m, band = 9 * n, VELOCITY_BIAS_BAND  # V (3) and B (6) per keyframe
    H_VV, H_VX = H[:m, :m], H[:m, m:]
    lower = np.zeros((band + 1, m))
    for d in range(band + 1):
        lower[d, :m - d] = np.diagonal(H_VV, -d)
    try:
        chol = scipy.linalg.cholesky_banded(lower, lower=True)
        Y = scipy.linalg.cho_solve_banded((chol, True), H_VX)
        # S = H_XX - H_VX^T Y, H_VX's rows of keyframe k non-zero at the poses of k-1, k, k+1 only
        S = H[m:, m:]  # (in place: H_VX, above it, is all that is read of H from here)
        for k in range(n):
            rows, cols = slice(9 * k, 9 * k + 9), slice(6 * max(k - 1, 0), 6 * min(k + 2, n))
            S[cols] -= H_VX[rows, cols].T @ Y[rows]
        L_S = scipy.linalg.cholesky(S, lower=True)
    except np.linalg.LinAlgError:
        return None
    # S^-1 = L_S^-T L_S^-1: its 6x6 diagonal blocks from the columns of L_S^-1 alone
    L_S_inv, info = scipy.linalg.lapack.dtrtri(L_S, lower=1)
    if info != 0:
        return None
    blocks = L_S_inv.reshape(6 * n, n, 6)
    return np.einsum("ika,ikb->kab", blocks, blocks)


SOLVER = Isam2Solver
