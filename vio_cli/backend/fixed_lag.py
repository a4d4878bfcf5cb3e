"""`--solver fixed-lag`: the back end over a sliding window of `fixed_lag.lag_s` seconds.

gtsam.IncrementalFixedLagSmoother runs iSAM2 (with `smoother.isam2_params(cfg)`) on the keyframes
of the last `lag_s` seconds; at each update the variables older than (newest - lag_s) are
eliminated first and marginalised (ISAM2::marginalizeLeaves): the factors on them are replaced by
their Gaussian marginal on the remaining variables, linearised at the current linearisation point,
whose variables iSAM2 then never relinearises again. The graph is the one of the other solvers
(smoother._GraphBuilder: prior, eq. 45 IMU factors, eq. 46-48 bias random walk, one structureless
vision factor per track, Sec. VII), so each update costs O(window), not O(trajectory).

The trap (issue 4): a track's vision factor that observes a leaving pose must not outlive it --
the builder would later grow it (remove + re-add with every observation) and re-reference the
marginalised pose, which no longer exists. (GTSAM 4.3.0's marginalizeLeaves itself linearises
such a factor into the marginal without error.) So before the update that marginalises the pose,
such a factor is left in the graph for the smoother to marginalise with the pose: what it knew
about the poses that stay is kept in the marginal, and the feature's later observations start a
new track (each observation is used once). Measured on the paper's scenario, 5 s lag: position
RMSE 0.29 m over 120 m, 1.5x full iSAM2's; median update 7 ms, flat, vs 2.1 ms for iSAM2: the
leaving keyframes must be eliminated first, so every update re-eliminates the whole window
(benchmarks/bench_fixed_lag.py).

Kimera-VIO's way -- remove the factor (`factorsToRemove`) and rebuild it from its in-window
observations -- was tried and dropped: the marginal then holds no vision information at all
(a keyframe's position covariance when it left the window was up to 75x what it was when it was
newest), and the estimate drifted by metres (paper scenario, 40 s, 3 s lag: ATE 26 m against
0.17 m; 10 s lag: 3.0 m), while full iSAM2 with the same truncated tracks (vision.max_track_span
8) stays at 0.12 m.

Limits (measured on the paper's scenario): whenever the marginal gets no vision
information the window drifts away the same way -- a feature gap longer than the lag (3 s lag,
5 s gap: ATE 3.4 m; with a 5 s lag: 0.15 m, full iSAM2 0.13 m), or vision.max_track_span > 0,
which drops old observations before they reach the marginal (30 s: 3.2 m), or a still start
whose tracks stay below vision.min_parallax_px (EuRoC V1_02's real IMU with synthetic tracks: the
real-time estimate -- full iSAM2's as well -- dead-reckons metres away before take-off; full
smoothing repairs the past later, a window cannot; with min_parallax_px 0: ATE 0.036 m). Keep
the lag above the longest expected feature gap, max_track_span at 0, and the parallax gate off
for recordings that start still.

A track without a vision factor yet (too few observations, or below vision.min_parallax_px)
keeps its in-window observations.

What the result holds (OptimizeResult):
* states of a marginalised keyframe: its estimate at the last update it was in the window
  (no later smoothing reaches it); keyframes still in the window at the end: the final estimate;
* pose_cov: the pose marginal at that same moment (the final marginal for the last window);
* pose_cov_newest, R_newest, p_newest: the marginal and estimate of X(i) right after the update in
  which keyframe i was the newest (the real-time view, as for iSAM2);
* timing_update_ms: smoother.update (+ isam2.extra_iterations) and reading the newest state, as
  for iSAM2; the covariances with the read-out of leaving states (stats covariance_ms) and the
  bookkeeping of the leaving tracks (stats prune_ms) are timed separately;
* stats window_variables: the number of variables in the smoother after each update.
"""

from __future__ import annotations

import time

import gtsam
import numpy as np

from vio_cli.backend.config import OptimizeConfig
from vio_cli.backend.errors import BackendError, describe_gtsam_error
from vio_cli.backend.factors import B, V, X, bias_vectors
from vio_cli.backend.smoother import OptimizeResult, _check_state, _GraphBuilder, _newest, _Track, isam2_params


def _smoother_latest(smoother: gtsam.IncrementalFixedLagSmoother, i: int):
    """The estimate of keyframe i only (the window's back-substitution stops at unchanged cliques)."""
    return (smoother.calculateEstimatePose3(X(i)), np.asarray(smoother.calculateEstimateVector(V(i))),
            smoother.calculateEstimateConstantBias(B(i)))


def _marginalise_leaving_tracks(builder: _GraphBuilder, tracks: list[tuple[int, _Track]], first_kept: int) -> None:
    """The vision factors of `tracks` ((feature id, track)) that observe a keyframe before
    `first_kept` stay in the graph, for the smoother to marginalise with that keyframe; their
    tracks end there (a later observation of the feature starts a new track and factor, so that no
    observation enters twice). Tracks without a factor keep their in-window observations."""
    for fid, tr in tracks:
        if not tr.obs or tr.obs[0][0] >= first_kept:
            continue
        if tr.factor is None:
            tr.obs = [o for o in tr.obs if o[0] >= first_kept]
        else:
            del builder.smart_factors[id(tr.factor)]
            tr.factor, tr.slot, tr.obs = None, None, []
        if not tr.obs and builder.tracks.get(fid) is tr:
            del builder.tracks[fid]  # also keeps builder.tracks O(window)


def _run_fixed_lag(builder: _GraphBuilder, cfg: OptimizeConfig, n: int, progress) -> OptimizeResult:
    lag = cfg.fixed_lag.lag_s
    kf_t = builder.kf_t
    # smoother timestamps in seconds since the first keyframe (float64: exact to ~1e-12 s)
    t_s = (kf_t - kf_t[0]) * 1e-9
    smoother = gtsam.IncrementalFixedLagSmoother(lag, isam2_params(cfg))
    tracks_at: list[list[tuple[int, _Track]]] = []  # (feature id, track) observed at each keyframe
    first_in_window = 0
    pose, vel, bias = [None] * n, [None] * n, [None] * n
    cov = np.full((n, 6, 6), np.nan)
    newest_cov, newest_pose = [], []
    t_kf, t_nf, t_ms = [], [], []
    cov_ms, prune_ms, window_vars, removed_factors, reelim = [], [], [], [], []
    latest = None
    for i in range(n):
        where = f"keyframe {i} (t = {kf_t[i]} ns)"
        factors, values, grown, new_smart, replaced = builder.keyframe(i, latest)
        assert not grown, "vision.growth = affected-keys is rejected for fixed-lag by OptimizeConfig.validate"
        tracks_at.append([(int(fid), builder.tracks[int(fid)]) for fid in builder.obs[i][0]])
        # the keyframes this update marginalises: exactly the smoother's rule
        # (IncrementalFixedLagSmoother::findKeysBefore(newest - lag), strictly older)
        first_kept = first_in_window
        while first_kept < i and t_s[first_kept] < t_s[i] - lag:
            first_kept += 1
        t0 = time.perf_counter()
        try:
            for k in range(first_in_window, first_kept):  # their last moment in the window
                pose[k], vel[k], bias[k] = _smoother_latest(smoother, k)
                cov[k] = smoother.marginalCovariance(X(k))
        except RuntimeError as exc:
            raise BackendError(f"{where}: marginal before marginalising: {describe_gtsam_error(exc, kf_t)}") from None
        t1 = time.perf_counter()
        pending = {id(tr): (tr, pos) for tr, pos in ((builder.tracks[fid], pos) for fid, pos in new_smart)}
        leaving = {id(tr): (fid, tr) for k in range(first_in_window, first_kept) for fid, tr in tracks_at[k]}
        _marginalise_leaving_tracks(builder, list(leaving.values()), first_kept)
        remove = list(replaced)
        for k in range(first_in_window, first_kept):
            tracks_at[k] = []  # never needed again: keeps the bookkeeping O(window)
        graph = gtsam.NonlinearFactorGraph()
        for f in factors:
            graph.push_back(f)
        stamps = {key: float(t_s[i]) for key in (X(i), V(i), B(i))}
        t2 = time.perf_counter()
        try:
            smoother.update(graph, values, stamps, remove)
            isam_result = smoother.getISAM2Result()  # before the extra updates overwrite it
            slots = isam_result.getNewFactorsIndices()
            reelim.append(isam_result.getVariablesReeliminated())
            for _ in range(cfg.isam2.extra_iterations):
                smoother.update()
            latest = _smoother_latest(smoother, i)
        except (RuntimeError, IndexError) as exc:  # IndexError: GTSAM's std::out_of_range (a missing key)
            raise BackendError(f"{where}: {describe_gtsam_error(exc, kf_t)}") from None
        t3 = time.perf_counter()
        try:
            newest_cov.append(smoother.marginalCovariance(X(i)))
        except RuntimeError as exc:
            raise BackendError(f"{where}: marginal of the newest pose: {describe_gtsam_error(exc, kf_t)}") from None
        newest_pose.append(latest[0])
        t4 = time.perf_counter()
        first_in_window = first_kept
        for tr, pos in pending.values():
            tr.slot = int(slots[pos])
        t_ms.append((t3 - t2) * 1e3)
        cov_ms.append((t1 - t0 + t4 - t3) * 1e3)
        prune_ms.append((t2 - t1) * 1e3)
        window_vars.append(len(smoother.timestamps()))
        removed_factors.append(len(remove))
        t_kf.append(i)
        t_nf.append(smoother.getFactors().nrFactors())
        _check_state(i, int(kf_t[i]), *latest, cfg)
        if progress is not None:
            progress(i + 1, n)
    try:
        est = smoother.calculateEstimate()
        for k in range(first_in_window, n):
            pose[k], vel[k], bias[k] = est.atPose3(X(k)), np.asarray(est.atVector(V(k))), est.atConstantBias(B(k))
            cov[k] = smoother.marginalCovariance(X(k))
    except RuntimeError as exc:
        raise BackendError(f"final marginals: {describe_gtsam_error(exc, kf_t)}") from None
    biases = [bias_vectors(b) for b in bias]
    return OptimizeResult(
        t_ns=np.asarray(kf_t[:n], np.int64), R=np.array([q.rotation().matrix() for q in pose]),
        p=np.array([q.translation() for q in pose]), v=np.array(vel),
        bias_gyro=np.array([b[0] for b in biases]), bias_acc=np.array([b[1] for b in biases]),
        pose_cov=cov, timing_keyframe=np.array(t_kf),
        timing_num_factors=np.array(t_nf), timing_update_ms=np.array(t_ms),
        stats=dict(smart_factors=builder.num_smart, keyframes=n, **builder.vision_summary(est),
                   window_keyframes_final=n - first_in_window, window_variables=np.array(window_vars),
                   factors_removed=np.array(removed_factors), variables_reeliminated=np.array(reelim),
                   covariance_ms=np.array(cov_ms),
                   prune_ms=np.array(prune_ms)),
        **_newest(newest_pose, newest_cov))
