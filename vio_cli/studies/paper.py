"""`vio paper FIGURE`: one of the paper's experiments, as a PNG, the CSV behind it and a summary.md
that puts our figures beside the paper's own statements.

The figures are computed by the other study modules (consistency: Fig. 9, its runs a sweep on every
core or a Dask cluster; bias_correction: Fig. 11; euler_vs_manifold: Fig. 12, 13); this module only
runs them at full or --quick size, draws and writes.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from vio_cli.io.atomic import write_files
from vio_cli.io.errors import InputError
from vio_cli.studies.sweep import SweepItem, SweepOptions, run_sweep


@dataclass(frozen=True)
class FigureRequest:
    quick: bool = False
    runs: int | None = None  # Monte Carlo runs / trials (None: the figure's own)
    out_dir: Path = Path(".")  # where the figure goes; sweeps keep their items in out_dir/items
    sweep: SweepOptions = SweepOptions()


@dataclass(frozen=True)
class PaperFigure:
    name: str  # fig11, ...
    png: bytes
    csv: str
    summary: str  # Markdown


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=110)
    finally:
        plt.close(fig)
    return buf.getvalue()


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fig11(req: FigureRequest) -> PaperFigure:
    quick, runs = req.quick, req.runs
    from vio_cli.studies.bias_correction import bias_correction_errors

    magnitudes = np.linspace(0.04, 0.2, 5 if quick else 9)
    r = bias_correction_errors(magnitudes, n_trials=runs or (10 if quick else 100))
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for k, (ax, label) in enumerate(zip(axes, ("rotation [rad]", "velocity [m/s]", "position [m]"))):
        ax.semilogy(magnitudes, r.errors[:, k], "o-", label="first-order correction error (eq. 44)")
        ax.semilogy(magnitudes, r.changes[:, k], "s--", label="change it accounts for")
        ax.set_xlabel("bias perturbation |delta b|")
        ax.set_title(label)
    axes[0].legend(fontsize=7)
    fig.suptitle("Fig. 11: first-order bias correction vs integrating again")
    fig.tight_layout()
    csv = "perturbation,error_rot_rad,error_vel_mps,error_pos_m,change_rot_rad,change_vel_mps,change_pos_m\n" + "".join(
        f"{m:.3f}," + ",".join(f"{x:.6e}" for x in (*e, *c)) + "\n" for m, e, c in zip(magnitudes, r.errors, r.changes))
    slope = np.polyfit(np.log(magnitudes), np.log(r.errors), 1)[0]
    share = 100 * r.errors[-1] / r.changes[-1]
    summary = (f"# Fig. 11: first-order bias correction\n\n"
               f"Paper: \"The errors resulting from the first-order approximation are negligible, even for the "
               f"relatively large bias perturbations.\"\n\nOurs ({len(magnitudes)} magnitudes 0.04-0.2, "
               f"{runs or (10 if quick else 100)} trials of 100 samples): at 0.2 the error is "
               f"{r.errors[-1, 0]:.2e} rad, {r.errors[-1, 1]:.2e} m/s, {r.errors[-1, 2]:.2e} m, that is "
               f"{share[0]:.2f} %, {share[1]:.2f} %, {share[2]:.2f} % of the change the correction accounts for; "
               f"it grows as the perturbation to the power {slope[0]:.2f}, {slope[1]:.2f}, {slope[2]:.2f} "
               f"(second order: 2).\n")
    return PaperFigure("fig11", _png(fig), csv, summary)


def fig12(req: FigureRequest) -> PaperFigure:
    quick, runs = req.quick, req.runs
    from vio_cli.studies.euler_vs_manifold import integration_errors, log_likelihood_under_transformations

    rates = np.linspace(1.0, 3.0, 3 if quick else 9)
    dts = np.array([0.001, 0.005, 0.01, 0.02])
    e = integration_errors(rates, dts, n_axes=runs or (5 if quick else 50))
    angles = np.linspace(0, 180, 7 if quick else 19)
    ll = log_likelihood_under_transformations(angles, n_trials=runs or (5 if quick else 50))
    plt = _pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    for i, dt in enumerate(dts):
        a.semilogy(rates, e.euler_deg[i], "o-", label=f"Euler, dt = {dt * 1e3:g} ms")
    a.semilogy(rates, np.maximum(e.manifold_deg.max(axis=0), 1e-16), "k--", label="on-manifold (all dt)")
    a.set_xlabel("|omega| [rad/s]")
    a.set_ylabel("rotation error after 1 s [deg]")
    a.legend(fontsize=7)
    a.set_title("(a) integration error")
    b.plot(angles, np.median(ll.euler, axis=1), "o-", label="Euler angles")
    b.plot(angles, np.median(ll.manifold, axis=1), "s-", label="SO(3)")
    b.set_xlabel("rotation of the world frame [deg]")
    b.set_ylabel("negative log-likelihood (median)")
    b.legend(fontsize=7)
    b.set_title("(b) under rigid transformations")
    fig.suptitle("Fig. 12: Euler angles against the on-manifold formulation")
    fig.tight_layout()
    rows = ["panel,x,dt_s,euler,manifold"]
    for i, dt in enumerate(dts):
        rows += [f"a,{r:.3f},{dt:g},{x:.6e},{y:.6e}" for r, x, y in zip(rates, e.euler_deg[i], e.manifold_deg[i])]
    rows += [f"b,{x:.1f},,{u:.6e},{v:.6e}" for x, u, v in
             zip(angles, np.median(ll.euler, axis=1), np.median(ll.manifold, axis=1))]
    spread = np.ptp(ll.euler, axis=0)
    summary = (f"# Fig. 12: Euler-angle integration and fairness\n\n"
               f"Paper: \"The integration error in Euler angles accumulates quickly when the sampling time dt or "
               f"the angular rate are large. On the other hand, the proposed approach ... is exact\"; \"the "
               f"SO(3) parametrization can be easily seen to be fair\".\n\n"
               f"Ours: (a) after 1 s at {rates[-1]:g} rad/s the Euler integration is off by "
               f"{e.euler_deg[-1, -1]:.3f} deg at dt = {dts[-1] * 1e3:g} ms and {e.euler_deg[0, -1]:.4f} deg at "
               f"dt = {dts[0] * 1e3:g} ms (growing with dt and |omega|); the on-manifold integration's largest "
               f"error is {e.manifold_deg.max():.1e} deg (round-off). (b) over world rotations of 0-180 deg the "
               f"Euler log-likelihood of the same estimate changes by a median {np.median(spread):.2f} (up to "
               f"{spread.max():.2f}); the SO(3) one by {np.ptp(ll.manifold, axis=0).max():.1e}.\n")
    return PaperFigure("fig12", _png(fig), "\n".join(rows) + "\n", summary)


def fig13(req: FigureRequest) -> PaperFigure:
    quick, runs = req.quick, req.runs
    from vio_cli.studies.euler_vs_manifold import covariance_kl_vs_pitch

    pitches = np.array([0, 30, 60, 75, 85, 88, 89.5]) if quick else np.array([0, 15, 30, 45, 60, 70, 80, 85, 87,
                                                                                 88, 89, 89.5])
    n = runs or (500 if quick else 4000)
    k = covariance_kl_vs_pitch(pitches, n_samples=n)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.semilogy(pitches, k.euler, "o-", color="tab:red", label="Euler angles (eq. 85)")
    ax.semilogy(pitches, k.manifold, "s-", color="tab:blue", label="on-manifold (eq. 63)")
    ax.semilogy(pitches, k.sampling, "k:", label=f"sampling floor ({n} samples)")
    ax.set_xlabel("maximum pitch [deg]")
    ax.set_ylabel("KL divergence to the sampled covariance")
    ax.legend(fontsize=7)
    fig.suptitle("Fig. 13: preintegrated rotation covariance near gimbal lock")
    fig.tight_layout()
    csv = "max_pitch_deg,kl_euler,kl_manifold,kl_sampling_floor\n" + "".join(
        f"{p:g},{a:.6e},{b:.6e},{c:.6e}\n" for p, a, b, c in zip(pitches, k.euler, k.manifold, k.sampling))
    summary = (f"# Fig. 13: rotation covariance, Euler angles against the manifold\n\n"
               f"Paper: \"The Euler angle parametrization degrades close to the singularity at 90 deg while the "
               f"proposed on-manifold approach is accurate regardless of the motion.\"\n\n"
               f"Ours ({n} Monte Carlo draws per pitch): KL of the Euler covariance {k.euler[0]:.4f} at 0 deg, "
               f"{k.euler[-1]:.4f} at {pitches[-1]:g} deg ({k.euler[-1] / max(k.euler[0], 1e-12):.0f}x); the "
               f"on-manifold one stays between {k.manifold.min():.4f} and {k.manifold.max():.4f} (the sampling "
               f"floor is about {k.sampling[0]:.4f}).\n")
    return PaperFigure("fig13", _png(fig), csv, summary)


# Fig. 9's real-time estimate is consistent with 1 cm position relinearisation (the default 5 cm, chosen
# for speed at real scale, leaves it overconfident: README, "The one thing that got worse")
FIG9_OPTIMIZE = ("isam2.relinearize_threshold.position=0.01",)


def fig9(req: FigureRequest) -> PaperFigure:
    from vio_cli.studies.consistency import SKIP_KEYFRAMES, load_runs, nees_run, summarise

    runs = req.runs or (4 if req.quick else 50)
    duration = 20.0 if req.quick else None
    items = [SweepItem(f"seed_{seed:04d}", (seed, duration, FIG9_OPTIMIZE)) for seed in range(runs)]
    sweep = run_sweep(nees_run, items, req.out_dir, ".npz", req.sweep,
                      preload=("vio_cli.backend.optimize", "vio_cli.simulation.dataset", "gtsam"))
    if sweep.failed:
        raise InputError(sweep.items_dir, f"{len(sweep.failed)} of {runs} runs failed ("
                                          + "; ".join(f"{k}: {v}" for k, v in sorted(sweep.failed.items())) + ")")
    newest, smoothed = load_runs([sweep.finished[it.key] for it in items])
    real, smooth = summarise(newest), summarise(smoothed)
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), sharex=True)
    k = np.arange(len(real["pose"]["average"]))
    for ax, block in zip(axes, ("pose", "position", "rotation")):
        lo, hi = real[block]["band"]
        ax.plot(k, real[block]["average"], lw=1, label="real-time estimate")
        ax.plot(k, smooth[block]["average"], lw=1, alpha=0.7, label="smoothed estimate")
        ax.axhspan(lo, hi, color="0.85", label=f"95 % band, {runs} runs")
        ax.set_title(f"{block} (dof {6 if block == 'pose' else 3})")
        ax.set_xlabel("keyframe")
    axes[0].set_ylabel("average NEES (eq. 58)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Fig. 9: consistency of iSAM2 with the preintegrated IMU factors")
    fig.tight_layout()
    blocks = ("pose", "position", "rotation")
    lines = ["keyframe," + ",".join(f"{w}_{b}" for w in ("newest", "smoothed") for b in blocks)]
    for i in k:
        lines.append(f"{i}," + ",".join(f"{est[b]['average'][i]:.6f}" for est in (real, smooth)
                                         for b in ("pose", "position", "rotation")))
    r = real["pose"]
    summary = (f"# Fig. 9: average NEES over {runs} Monte Carlo runs\n\n"
               f"Paper: the estimator is consistent: the average NEES of the pose stays inside the chi-square "
               f"acceptance band (about [5.0, 7.0] for 6 dof over 50 runs).\n\n"
               f"Ours ({runs} runs{', 20 s each' if duration else ''}, iSAM2 with "
               f"{', '.join(FIG9_OPTIMIZE)}; keyframes {SKIP_KEYFRAMES}.. end): real-time pose NEES median "
               f"{r['median']:.2f}, mean {r['mean']:.2f}, band [{r['band'][0]:.2f}, {r['band'][1]:.2f}], "
               f"{100 * r['in_band']:.0f} % of keyframes in it ({100 * r['above']:.0f} % above, "
               f"{100 * r['below']:.0f} % below); position {real['position']['mean']:.2f}, rotation "
               f"{real['rotation']['mean']:.2f} (3 dof); smoothed pose {smooth['pose']['mean']:.2f}.\n")
    return PaperFigure("fig9", _png(fig), "\n".join(lines) + "\n", summary)


FIGURES: dict[str, tuple[Callable[[FigureRequest], PaperFigure], str]] = {
    "fig9": (fig9, "average NEES of the real-time pose over Monte Carlo runs, with the chi-square band "
                   "(Sec. VIII-A2)"),
    "fig11": (fig11, "first-order bias correction error against the bias perturbation (Sec. VIII-A4)"),
    "fig12": (fig12, "Euler-angle integration error against rate and dt; log-likelihood under rigid "
                     "transformations (Sec. VIII-A5)"),
    "fig13": (fig13, "KL divergence of the preintegrated rotation covariance, Euler angles against the "
                     "manifold, against the maximum pitch (Sec. VIII-A5)"),
}


def run_paper_figure(name: str, out_dir: str | Path, quick: bool = False, runs: int | None = None,
                     sweep: SweepOptions | None = None) -> tuple[PaperFigure, list[Path]]:
    """Compute figure `name` and write OUT/NAME.png, OUT/NAME.csv and OUT/summary.md (a Monte Carlo
    figure's runs are sweep items, kept in OUT/items: a re-run skips the finished ones)."""
    figure = FIGURES[name][0](FigureRequest(quick, runs, Path(out_dir), sweep or SweepOptions()))
    written = write_files(out_dir, {f"{name}.png": figure.png, f"{name}.csv": figure.csv.encode(),
                                    "summary.md": figure.summary.encode()})
    return figure, written
