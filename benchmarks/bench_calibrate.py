"""Accuracy and speed of `vio calibrate` (issue 13: "errors < 0.5 deg and < 1 ms on renders with a known
rotation and offset; report what it finds on the phone recording").

    python benchmarks/bench_calibrate.py [--seconds 6] [--consistency-runs 30] [--skip-phone]

(a) Renders (`vio simulate --render`, 376x240, fast turns about all axes) with several known camera
    rotations and camera clock offsets (vio simulate's camera.clock_offset_s): the rotation error (deg), the
    offset error (ms), each beside its stated 1-sigma, the pairs and the residual; the medians. One
    extra case keeps the default 5 cm lever arm between camera and IMU, which the rotation-only visual
    model reads partly as rotation (a bias growing with lever arm / scene depth).
(b) Synthetic pair rotations (vio_cli.studies.calibration_synthetic, exact answers, gyro and visual
    noise): the NEES of (rotation, offset, bias) over --consistency-runs seeds (7 expected when the
    stated covariance is right).
(c) The phone recording (../shared/data/phone_handheld_desk): what `vio calibrate` finds or why it
    refuses, with its timing, and the same fit with the angle-ratio check switched off (diagnostic
    only, not a calibration).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from click.testing import CliRunner

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from vio_cli.calibration.align import CalibrationRefused, calibrate_rotations  # noqa: E402
from vio_cli.calibration.config import CalibrateConfig  # noqa: E402
from vio_cli.cli.main import cli  # noqa: E402
from vio_cli.config import load_config  # noqa: E402
from vio_cli.geometry import so3  # noqa: E402
from vio_cli.pipeline.calibrate import calibrate_dataset  # noqa: E402
from vio_cli.studies.calibration_synthetic import synthetic_calibration_data  # noqa: E402

PHONE = REPO.parent / "shared" / "data" / "phone_handheld_desk"
COMMAND = "python benchmarks/bench_calibrate.py"
DEFAULT_MOUNT = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0.0]])  # configs/simulation.yaml camera.T_BC
# (rotation of the mount about body x, y, z in deg, camera clock ahead of the IMU's by this many s, lever arm m)
CASES = [((10.0, -20.0, 15.0), 0.0237, 0.0), ((0.0, 0.0, 0.0), -0.0512, 0.0), ((-35.0, 5.0, 60.0), 0.0803, 0.0),
         ((90.0, 0.0, 0.0), -0.0031, 0.0), ((10.0, -20.0, 15.0), 0.0237, 0.05)]


def angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(so3.log(R_a.T @ R_b))))


def render(out: Path, T_BC: np.ndarray, seconds: float, clock_offset_s: float) -> None:
    """The render, its camera clock clock_offset_s ahead of the IMU's (camera.clock_offset_s)."""
    T = ",".join(repr(float(x)) for x in T_BC.ravel())
    args = ["simulate", "-o", str(out), "--render", "--duration", str(seconds),
            "--set", f"camera.clock_offset_s={clock_offset_s!r}",
            "--set", "trajectory.preset=fast_rotation", "--set", "camera.resolution=[376,240]",
            "--set", "camera.focal_length=200", "--set", f"camera.T_BC=[{T}]",
            "--set", "camera.max_observations_per_frame=5",  # tracks.csv only (unused); the images are whole
            "--set", "trajectory.attitude.roll_amplitude_deg=20",
            "--set", "trajectory.attitude.roll_frequency_hz=0.7",
            "--set", "trajectory.attitude.pitch_amplitude_deg=20",
            "--set", "trajectory.attitude.pitch_frequency_hz=0.9"]
    res = CliRunner().invoke(cli, args)
    if res.exit_code != 0:
        raise SystemExit(res.output)


def visual_error_vs_groundtruth(run, dataset: Path, true_offset_s: float) -> tuple[float, float]:
    """RMS (deg) of the visual pair rotations against the render's exact camera rotations, and the time
    shift (ms; positive: the images show the rotation of a later time) that best explains that error
    (least squares on the offset's signature w1 - R_B1B2^T w0 of vio_cli.calibration.align, beside a
    linear map of the rotation vector)."""
    from vio_cli.calibration.align import gyro_rates, gyro_rotations
    from vio_cli.data import interpolate_groundtruth
    from vio_cli.io.dataset import open_dataset

    ds = open_dataset(dataset)
    v = run.visual
    R_BC = ds.camera_sensor().T_BS[:3, :3]
    gt = ds.groundtruth()
    shift = int(round(true_offset_s * 1e9))  # the frames' true times on the IMU clock
    a, b = interpolate_groundtruth(gt, v.t0_ns + shift).R, interpolate_groundtruth(gt, v.t1_ns + shift).R
    R_true = R_BC.T @ np.swapaxes(a, 1, 2) @ b @ R_BC
    r = so3.log(np.swapaxes(R_true, 1, 2) @ v.R_C1C2)
    imu = ds.imu()
    zero = np.zeros(3)
    R_B = gyro_rotations(imu, v.t0_ns, v.t1_ns, true_offset_s, zero)
    u = (gyro_rates(imu, v.t1_ns + shift, zero) - np.einsum("nji,nj->ni", R_B, gyro_rates(imu, v.t0_ns + shift, zero)))
    u = u @ R_BC  # camera frame
    phi = so3.log(R_true)
    A = np.zeros((3 * len(r), 10))
    for i in range(3):
        A[i::3, 0] = u[:, i]
        A[i::3, 1 + 3 * i:4 + 3 * i] = phi
    lag = np.linalg.lstsq(A, r.reshape(-1), rcond=None)[0][0]
    return float(np.degrees(np.sqrt((r ** 2).sum(axis=1).mean()))), float(lag * 1e3)


def renders(seconds: float) -> None:
    print(f"(a) renders, {seconds:g} s each, 376x240 at 20 Hz, fast_rotation + 20 deg roll/pitch wobble; "
          f"command per case: vio calibrate DATASET -o sensor.yaml")
    print(f"{'mount rot (deg)':>20} {'clock':>8} {'lever':>6} | {'rot err':>8} {'1-sigma':>8} | {'off err':>8} "
          f"{'1-sigma':>8} | {'pairs':>5} {'resid':>6} {'time':>6}")
    rot_err, off_err, lags, visual_rms = [], [], [], []
    cfg = CalibrateConfig()
    with tempfile.TemporaryDirectory() as tmp:
        for k, (angles, clock_s, lever) in enumerate(CASES):
            T = np.eye(4)
            T[:3, :3] = so3.exp(np.radians(angles)) @ DEFAULT_MOUNT
            T[:3, 3] = [lever, 0.0, 0.0]
            ds = Path(tmp) / f"case{k}"
            render(ds, T, seconds, clock_s)
            t0 = time.perf_counter()
            run = calibrate_dataset(ds, cfg)
            elapsed = time.perf_counter() - t0
            r = run.result
            e_rot = angle_deg(r.R_BC, T[:3, :3])
            e_off = (r.time_offset_s + clock_s) * 1e3  # the true offset is -clock_s
            if lever == 0:
                rot_err.append(e_rot)
                off_err.append(abs(e_off))
                rms, lag = visual_error_vs_groundtruth(run, ds, -clock_s)
                lags.append(lag)
                visual_rms.append(rms)
            print(f"{str(angles):>20} {clock_s * 1e3:+7.1f}ms {lever:5.2f}m | {e_rot:7.3f}d "
                  f"{r.sigma_angle_deg:7.3f}d | {e_off:+7.3f}ms {r.sigma_offset_s * 1e3:6.3f}ms | "
                  f"{r.n_pairs:5d} {r.residual_rms_deg:5.3f}d {elapsed:5.1f}s")
    print(f"    median over the {len(rot_err)} cases without lever arm: rotation error "
          f"{statistics.median(rot_err):.3f} deg (max {max(rot_err):.3f}; target < 0.5), |offset error| "
          f"{statistics.median(off_err):.3f} ms (max {max(off_err):.3f}; target < 1)")
    print(f"    the visual pair rotations against the renders' exact camera rotations: RMS "
          f"{statistics.median(visual_rms):.3f} deg, and they behave as if taken "
          f"{statistics.median(lags):+.3f} ms after their timestamps "
          f"(median; fitted on the offset's signature): the offset bias comes from the images' rotations, upstream "
          f"of the alignment")


def consistency(runs: int) -> None:
    R = so3.exp(np.radians([30.0, -50.0, 100.0]))
    offset, bias = 0.0377, np.array([0.004, -0.006, 0.003])
    nees, times = [], []
    for seed in range(runs):
        visual, imu = synthetic_calibration_data(R, offset, bias=bias, gyro_noise_density=2e-3, visual_noise_rad=3e-3,
                                                 seed=seed)
        t0 = time.perf_counter()
        res = calibrate_rotations(visual, imu, CalibrateConfig())
        times.append(time.perf_counter() - t0)
        e = np.concatenate([so3.log(R.T @ res.R_BC), [res.time_offset_s - offset], res.gyro_bias - bias])
        nees.append(float(e @ np.linalg.solve(res.covariance[:7, :7], e)))  # (the parallax q's true value is 0)
    print(f"(b) synthetic pairs (12 s, 20 Hz, gyro 2e-3 rad/s/sqrt(Hz), visual 3 mrad/axis), {runs} seeds: mean NEES "
          f"{np.mean(nees):.2f} (7 expected; 95 % band {7 - 1.96 * np.sqrt(14 / runs):.2f}-"
          f"{7 + 1.96 * np.sqrt(14 / runs):.2f}), median alignment time {statistics.median(times) * 1e3:.0f} ms")


def phone() -> None:
    print(f"(c) phone recording {PHONE}: command  vio calibrate {PHONE}")
    if not (PHONE / "mav0").is_dir():
        print("    absent; skipped")
        return
    cfg = CalibrateConfig()
    t0 = time.perf_counter()
    try:
        run = calibrate_dataset(PHONE, cfg)
        print(f"    found ({time.perf_counter() - t0:.1f} s):")
        for line in run.summary_lines():
            print("    " + line)
    except CalibrationRefused as exc:
        print(f"    refused after {time.perf_counter() - t0:.1f} s (exit 2): {exc}")
    relaxed = load_config(CalibrateConfig, None, ["checks.max_angle_ratio_error=1000"])
    for max_offset in (0.1, 0.3):
        cfg = dataclasses.replace(relaxed, alignment=dataclasses.replace(relaxed.alignment, max_offset_s=max_offset))
        try:
            run = calibrate_dataset(PHONE, cfg)
        except CalibrationRefused as exc:
            print(f"    diagnostic, angle-ratio check off, offsets +-{max_offset * 1e3:.0f} ms: refused: {exc}")
            continue
        r = run.result
        print(f"    diagnostic, angle-ratio check off, offsets +-{max_offset * 1e3:.0f} ms: angle ratio "
              f"{r.angle_ratio:.3f}, residual RMS {r.residual_rms_deg:.2f} deg, rotation 1-sigma "
              f"{r.sigma_angle_deg:.2f} deg, offset {r.time_offset_s * 1e3:+.1f} +- {r.sigma_offset_s * 1e3:.1f} ms, "
              f"{r.n_pairs} pairs, {len(run.repeated_t_ns)} repeated frames dropped; visual angle per pair median "
              f"{np.degrees(np.median(np.linalg.norm(so3.log(run.visual.R_C1C2), axis=1))):.2f} deg")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--consistency-runs", type=int, default=30)
    ap.add_argument("--skip-phone", action="store_true")
    args = ap.parse_args()
    print(f"command: {COMMAND} --seconds {args.seconds:g} --consistency-runs {args.consistency_runs}")
    renders(args.seconds)
    consistency(args.consistency_runs)
    if not args.skip_phone:
        phone()


if __name__ == "__main__":
    main()
