"""Step 1 of the visual-inertial initialiser: up-to-scale structure from motion of a window of
keyframes (VINS-Mono Sec. V-A): the essential matrix between the window's first keyframe and the
latest one with enough rotation-compensated parallax (5-point RANSAC, cv2.findEssentialMat /
recoverPose), triangulation, PnP (cv2.solvePnPRansac) for the other keyframes, and a small bundle
adjustment (GTSAM Levenberg-Marquardt on projection factors, Huber) with the first camera fixed and the
reference baseline held at 1 (the gauge)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vio_cli.backend.config import VisualInertialInitConfig
from vio_cli.backend.init.visual_inertial.excitation import NotExcited

# features the window's first keyframe and its reference keyframe must share: fewer do not determine an
# essential matrix robustly, nor a scale for the window
MIN_SHARED_FEATURES = 20
# px: the essential-matrix and PnP RANSAC threshold and the bundle adjustment's Huber threshold, a little
# above the pixel noise of a good front end (1 px)
RANSAC_THRESHOLD_PX = 1.5
MIN_PNP_POINTS = 8  # triangulated features a keyframe must see for its PnP (the minimal solver needs 4)
# deg: features seen under less parallax stay out of the bundle adjustment (an ill-determined depth)
MIN_TRIANGULATION_ANGLE_DEG = 2.0
# px: RMS reprojection error after the bundle adjustment (and after the refinement) above which the
# window's structure is wrong (a few px: the bundle adjustment's Huber leaves outliers in the RMS)
MAX_REPROJECTION_PX = 3.0
# Levenberg-Marquardt iterations of the bundle adjustment at most. The windows that ran on to 50 (5 of 15 on
# V1_02 semi-real from 40 s, 85-170 ms each) were windows the initialiser refuses anyway; at 20 instead of 50,
# bench_online.py's 32 moving starts give the same estimates (31 bit for bit; one, whose accepted window
# needs more, within 1e-5 m) and the initialiser takes 10-17 % less time
SFM_MAX_ITERATIONS = 20


@dataclass(frozen=True)
class SfmWindow:
    """Up-to-scale camera poses of a window in the frame of its first camera (c0)."""

    R_c0_c: np.ndarray  # (N,3,3) camera orientations
    p_c0_c: np.ndarray  # (N,3) camera centres, in units of the reference baseline
    reference: int  # window index of the keyframe paired with the first one (essential matrix)
    parallax_px: float  # median rotation-compensated parallax of that pair
    num_points: int
    reprojection_rms_px: float


def _normalized(uv: np.ndarray, K: np.ndarray) -> np.ndarray:
    return (np.asarray(uv, float) - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])


def _triangulate(poses: dict, views: dict) -> np.ndarray | None:
    """Linear (DLT) triangulation of one feature from its views {frame: xy} in known cameras."""
    rows = []
    for k, xy in views.items():
        if k in poses:
            P = np.column_stack(poses[k])
            rows += [xy[0] * P[2] - P[0], xy[1] * P[2] - P[1]]
    if len(rows) < 4:
        return None
    _, _, Vt = np.linalg.svd(np.asarray(rows))
    X = Vt[-1]
    if abs(X[3]) < 1e-12:
        return None
    X = X[:3] / X[3]
    for k in views:
        if k in poses and (poses[k][0] @ X + poses[k][1])[2] <= 0:
            return None
    return X


def _triangulation_angle(X: np.ndarray, centres: list) -> float:
    """The largest angle between the rays from the camera centres to X."""
    rays = np.array([X - c for c in centres])
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    return float(np.arccos(np.clip((rays @ rays.T).min(), -1.0, 1.0)))


def _bundle_adjustment(poses: dict, points: dict, views: dict, reference: int, K: np.ndarray,
                       cfg: VisualInertialInitConfig) -> tuple[list, list, float]:
    """Levenberg-Marquardt on the window's reprojection errors (GTSAM: a GenericProjectionFactorCal3_S2
    per observation, Huber at RANSAC_THRESHOLD_PX, sigma 1 px; sparse Cholesky), from the PnP poses
    (world c0 -> camera, {k: (R, t)}) and the triangulated points. The gauge: camera 0 at the identity
    and the reference baseline 1 (a prior and a range factor, then made exact). Returns the cameras'
    (R_ck_c0, t_ck_c0) in window order and the RMS reprojection error (px) over all observations."""
    import gtsam
    from gtsam.symbol_shorthand import L
    from gtsam.symbol_shorthand import X as C

    n = len(poses)
    cal = gtsam.Cal3_S2(float(K[0, 0]), float(K[1, 1]), float(K[0, 1]), float(K[0, 2]), float(K[1, 2]))
    pixel = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Huber.Create(RANSAC_THRESHOLD_PX),
                                           gtsam.noiseModel.Isotropic.Sigma(2, 1.0))
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    for k in range(n):
        R, t = poses[k]
        values.insert(C(k), gtsam.Pose3(gtsam.Rot3(R.T), -R.T @ t))  # camera in c0
    # soft gauge priors (1e-3: tight against 1 px, yet LM converges in ~10 iterations where 1e-6 takes 50)
    graph.add(gtsam.PriorFactorPose3(C(0), gtsam.Pose3(), gtsam.noiseModel.Isotropic.Sigma(6, 1e-3)))
    graph.add(gtsam.RangeFactorPose3(C(0), C(reference), 1.0, gtsam.noiseModel.Isotropic.Sigma(1, 1e-3)))
    fx_fy = np.array([K[0, 0], K[1, 1]])
    for fid, X in points.items():
        values.insert(L(fid), np.asarray(X, float))
        for k, xy in views[fid].items():
            uv = xy * fx_fy + K[:2, 2]
            graph.add(gtsam.GenericProjectionFactorCal3_S2(uv, pixel, C(k), L(fid), cal))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(SFM_MAX_ITERATIONS)
    params.setRelativeErrorTol(1e-6)
    # Marquardt's scaling (damping by the Hessian's diagonal): the poses' and points' units differ, and
    # from PnP poses with a few gross reprojection errors plain LM gives up at its first steps
    params.setDiagonalDamping(True)
    optimizer = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
    result = optimizer.optimize()

    cams = [result.atPose3(C(k)) for k in range(n)]
    sq, m = 0.0, 0
    for fid in points:
        X = result.atPoint3(L(fid))
        for k, xy in views[fid].items():
            Xc = cams[k].transformTo(X)
            sq += float(np.sum(((Xc[:2] / Xc[2] - xy) * fx_fy) ** 2)) if Xc[2] > 0 else np.inf
            m += 1
    # the gauge made exact (the priors above are soft, for the solver's conditioning): camera 0 at the
    # identity, the reference baseline 1; the reprojection errors do not change under a similarity
    first = cams[0].inverse()
    cams = [first.compose(c) for c in cams]
    baseline = float(np.linalg.norm(cams[reference].translation()))
    Rs = [c.rotation().matrix().T for c in cams]
    ts = [-R @ c.translation() / baseline for R, c in zip(Rs, cams)]
    return Rs, ts, float(np.sqrt(sq / m))


def up_to_scale_sfm(observations: list, K: np.ndarray, R_C_C: list, cfg: VisualInertialInitConfig) -> SfmWindow:
    """Camera poses of a window of keyframes, up to scale (VINS-Mono Sec. V-A).

    observations: per keyframe (feature ids, undistorted pixels); R_C_C[k]: the gyro's rotation of
    camera 0 to camera k (R_C0Ck, from the preintegrated rotations through R_BC), used only to
    measure parallax without the rotation's share (a pure rotation has none). NotExcited when no
    pair has enough parallax and common features, or when the reconstruction fails.
    """
    import cv2

    f = float(K[0, 0])
    n = len(observations)
    feats: dict[int, dict[int, np.ndarray]] = {}
    for k, (ids, uv) in enumerate(observations):
        for fid, xy in zip(ids.tolist(), _normalized(uv, K)):
            feats.setdefault(int(fid), {})[k] = xy
    # the reference: the latest keyframe that shares enough features with the first and sees them
    # with enough parallax once the rotation is taken out (VINS-Mono's relativePose)
    best_parallax, best_inliers, reference = 0.0, 0, None
    cv2.setRNGSeed(0)  # RANSAC draws from OpenCV's global generator: same input, same output
    for ref in range(n - 1, 0, -1):
        common = [fid for fid, v in feats.items() if 0 in v and ref in v]
        if len(common) < MIN_SHARED_FEATURES:
            continue
        x0 = np.array([feats[fid][0] for fid in common])
        xr = np.array([feats[fid][ref] for fid in common])
        b = np.hstack([xr, np.ones((len(xr), 1))]) @ R_C_C[ref].T  # rays of ref in camera 0
        parallax = float(np.median(np.linalg.norm(b[:, :2] / b[:, 2:3] - x0, axis=1)) * f)
        best_parallax = max(best_parallax, parallax)
        if parallax < cfg.min_parallax_px:
            continue
        E, mask = cv2.findEssentialMat(x0, xr, focal=1.0, pp=(0.0, 0.0), method=cv2.RANSAC, prob=0.999,
                                       threshold=RANSAC_THRESHOLD_PX / f)
        if E is None or E.shape != (3, 3):
            continue
        inliers, R, t, mask = cv2.recoverPose(E, x0, xr, focal=1.0, pp=(0.0, 0.0), mask=mask)
        best_inliers = max(best_inliers, int(inliers))
        if inliers >= MIN_SHARED_FEATURES:
            reference = ref
            break
    if reference is None and best_parallax < cfg.min_parallax_px:
        raise NotExcited(f"too little parallax: median rotation-compensated parallax {best_parallax:.1f} px "
                         f"< {cfg.min_parallax_px} px (vi_init.min_parallax_px) between the window's first "
                         f"keyframe and any later one sharing {MIN_SHARED_FEATURES} features")
    if reference is None:
        raise NotExcited(f"essential matrix: at most {best_inliers} inliers < {MIN_SHARED_FEATURES} "
                         f"for any pair with enough parallax")
    poses = {0: (np.eye(3), np.zeros(3)), reference: (R, t.ravel() / np.linalg.norm(t))}  # world (c0) -> camera
    points: dict[int, np.ndarray] = {}

    def triangulate_all():
        for fid, v in feats.items():
            if fid not in points and sum(k in poses for k in v) >= 2:
                X = _triangulate(poses, v)
                if X is not None:
                    points[fid] = X

    triangulate_all()
    progress = True
    while progress and len(poses) < n:  # PnP for every keyframe that sees enough triangulated points
        progress = False
        for k in range(n):
            if k in poses:
                continue
            fids = [fid for fid, v in feats.items() if k in v and fid in points]
            if len(fids) < MIN_PNP_POINTS:
                continue
            ok, rvec, tvec, _ = cv2.solvePnPRansac(np.array([points[i] for i in fids]),
                                                   np.array([feats[i][k] for i in fids]), np.eye(3), None,
                                                   reprojectionError=RANSAC_THRESHOLD_PX / f,
                                                   flags=cv2.SOLVEPNP_ITERATIVE)
            if ok:
                poses[k] = (cv2.Rodrigues(rvec)[0], tvec.ravel())
                progress = True
        triangulate_all()
    if len(poses) < n:
        missing = min(set(range(n)) - set(poses))
        raise NotExcited(f"structure from motion: keyframe {missing} of the window sees fewer than "
                         f"{MIN_PNP_POINTS} triangulated features")
    # bundle adjustment. Points seen under less than min_triangulation_angle have an ill-determined
    # depth that slows the solver down without telling anything about the poses: left out
    centres = {k: -R.T @ t for k, (R, t) in poses.items()}
    pids = [fid for fid in sorted(points) if _triangulation_angle(points[fid], [centres[k] for k in feats[fid]])
            >= np.radians(MIN_TRIANGULATION_ANGLE_DEG)]
    if len(pids) < MIN_SHARED_FEATURES:
        raise NotExcited(f"structure from motion: {len(pids)} features seen under "
                         f"{MIN_TRIANGULATION_ANGLE_DEG} deg of parallax or more < {MIN_SHARED_FEATURES}")
    Rs, ts, rms = _bundle_adjustment(poses, {fid: points[fid] for fid in pids}, {fid: feats[fid] for fid in pids},
                                     reference, K, cfg)
    if not np.isfinite(rms) or rms > MAX_REPROJECTION_PX:
        raise NotExcited(f"structure from motion: reprojection RMS {rms:.2f} px > {MAX_REPROJECTION_PX} px")
    R_c0_c = np.array([Ri.T for Ri in Rs])
    p_c0_c = np.array([-Ri.T @ ti for Ri, ti in zip(Rs, ts)])
    return SfmWindow(R_c0_c, p_c0_c, reference, best_parallax, len(pids), rms)

