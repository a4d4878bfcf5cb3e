"""`vio paper FIGURE`: one of the paper's experiments, as a PNG, the CSV behind it and a summary.md
that puts our figures beside the paper's own statements.

The figures are computed by the other study modules (bias_correction: Fig. 11; euler_vs_manifold:
Fig. 12, 13); this module only runs them at full or --quick size, draws and writes.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from vio_cli.io.atomic import write_files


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


def fig11(quick: bool, runs: int | None) -> PaperFigure:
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


def fig12(quick: bool, runs: int | None) -> PaperFigure:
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


def fig13(quick: bool, runs: int | None) -> PaperFigure:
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


FIGURES: dict[str, tuple[Callable[[bool, int | None], PaperFigure], str]] = {
    "fig11": (fig11, "first-order bias correction error against the bias perturbation (Sec. VIII-A4)"),
    "fig12": (fig12, "Euler-angle integration error against rate and dt; log-likelihood under rigid "
                     "transformations (Sec. VIII-A5)"),
    "fig13": (fig13, "KL divergence of the preintegrated rotation covariance, Euler angles against the "
                     "manifold, against the maximum pitch (Sec. VIII-A5)"),
}


def run_paper_figure(name: str, out_dir: str | Path, quick: bool = False, runs: int | None = None
                     ) -> tuple[PaperFigure, list[Path]]:
    """Compute figure `name` and write OUT/NAME.png, OUT/NAME.csv and OUT/summary.md."""
    figure = FIGURES[name][0](quick, runs)
    written = write_files(out_dir, {f"{name}.png": figure.png, f"{name}.csv": figure.csv.encode(),
                                    "summary.md": figure.summary.encode()})
    return figure, written
