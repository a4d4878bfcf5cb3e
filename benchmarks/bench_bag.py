"""`vio convert` on a large synthetic bag: throughput (MB of images per second, target >= 50 MB/s) and
resident memory sampled through the run (target: flat, whatever the bag's size), beside the raw read
speed of the same bag with rosbags (every message's bytes, no deserializing, no writing) as reference.

    python benchmarks/bench_bag.py [--gb 1.0] [--storage ros1|sqlite3|mcap] [--repeat 1] [--bag PATH]

The bag is written once into a temporary folder (or kept at --bag, reused when it exists) with
vio_cli.io.bag_write: 752x480 mono8 images at 20 Hz (EuRoC's camera) of a camera panning over a
texture (blurred noise at three scales, plus per-frame sensor noise: compresses like a real image, not
like pure noise or a flat render) and 200 Hz IMU. Each configuration is a fresh `vio convert`
subprocess; its resident memory (VmRSS) is sampled every 0.1 s and printed at 10 %, 50 % and 90 % of
the run and at its peak. Figures are medians over --repeat runs.

PNG options measured on these frames (cv2.imencode, one core, median ms per frame, size / raw):
level 0 no filter 0.4 ms 1.00; level 1 'sub' filter 6.4 ms 0.56-0.68; level 1 adaptive filters (OpenCV's
default) 10.5 ms 0.53; on sample_data's renders level 1 'sub' 2.6 ms 0.13.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
WIDTH, HEIGHT, CAMERA_HZ, IMU_HZ = 752, 480, 20, 200


def texture(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """A scene: blurred noise at three scales (edges and blobs of every size, as in a room)."""
    import cv2

    out = np.zeros(shape, np.float32)
    for sigma, weight in ((2.0, 0.5), (8.0, 0.3), (32.0, 0.2)):
        layer = cv2.GaussianBlur(rng.normal(0, 1, shape).astype(np.float32), (0, 0), sigma)
        out += weight * layer / layer.std()
    return np.clip(128 + 45 * out, 0, 255).astype(np.float32)


def write_bag(path: Path, storage: str, gb: float) -> int:
    """The synthetic bag; the number of frames."""
    from vio_cli.io.bag_write import BagWriter

    rng = np.random.default_rng(0)
    n_frames = int(round(gb * 1e9 / (WIDTH * HEIGHT)))
    scene = texture(rng, (HEIGHT + 400, WIDTH + 1200))
    t0 = 1_600_000_000_000_000_000
    imu_per_frame = IMU_HZ // CAMERA_HZ
    with BagWriter(path, storage) as bag:
        for k in range(n_frames):
            phase = 2 * np.pi * k / 400  # a slow back-and-forth pan over the scene
            x = int(600 + 590 * np.sin(phase))
            y = int(200 + 190 * np.sin(1.7 * phase))
            pixels = scene[y:y + HEIGHT, x:x + WIDTH] + rng.normal(0, 2, (HEIGHT, WIDTH)).astype(np.float32)
            t_frame = t0 + k * (1_000_000_000 // CAMERA_HZ)
            for j in range(imu_per_frame):
                t = t_frame + j * (1_000_000_000 // IMU_HZ)
                bag.write("/imu0", bag.imu_message(t, (0.1 * np.cos(phase), 0.05, 0.0), (0.0, 0.0, 9.81)), t)
            bag.write("/cam0/image_raw", bag.image_message(t_frame, np.clip(pixels, 0, 255).astype(np.uint8)),
                      t_frame)
    return n_frames


def calibration(folder: Path) -> list[str]:
    cam = (REPO / "sample_data" / "mav0" / "cam0" / "sensor.yaml").read_text()
    (folder / "cam0.yaml").write_text(cam.replace("resolution: [376, 240]", f"resolution: [{WIDTH}, {HEIGHT}]"))
    return [str(folder / "cam0.yaml"), str(REPO / "sample_data" / "mav0" / "imu0" / "sensor.yaml")]


def bag_bytes(bag: Path) -> int:
    return sum(p.stat().st_size for p in bag.rglob("*")) if bag.is_dir() else bag.stat().st_size


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def timed(cmd: list[str]) -> tuple[float, list[float]]:
    """Wall time of `cmd` and its resident memory (MB) sampled every 0.1 s."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    samples = []
    while proc.poll() is None:
        rss = _rss_mb(proc.pid)
        if rss is not None:
            samples.append(rss)
        time.sleep(0.1)
    seconds = time.perf_counter() - started
    out = proc.stdout.read().decode()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out}")
    return seconds, samples


READ_ONLY = """
import sys
from pathlib import Path
from rosbags.highlevel import AnyReader
n = 0
with AnyReader([Path(sys.argv[1])]) as reader:
    for _, _, raw in reader.messages(connections=reader.connections):
        n += len(raw)
print(n)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gb", type=float, default=1.0, help="size of the synthetic bag's images")
    ap.add_argument("--storage", choices=("ros1", "sqlite3", "mcap"), default="ros1")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--bag", type=Path, default=None, help="keep the bag here (reused when it exists)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(dir=REPO.parent if os.access(REPO.parent, os.W_OK) else None) as tmp:
        tmp = Path(tmp)
        bag = args.bag or tmp / ("large.bag" if args.storage == "ros1" else f"large_{args.storage}")
        if not bag.exists():
            t = time.perf_counter()
            n = write_bag(bag, args.storage, args.gb)
            print(f"wrote {bag} ({n} frames of {WIDTH}x{HEIGHT} mono8 at {CAMERA_HZ} Hz, {IMU_HZ} Hz IMU, "
                  f"{bag_bytes(bag) / 1e6:.0f} MB) in {time.perf_counter() - t:.0f} s")
        size_mb = bag_bytes(bag) / 1e6
        calib = calibration(tmp)
        configs = [("raw read (rosbags, all topics, reference)", [sys.executable, "-c", READ_ONLY, str(bag)])]
        for level in (0, 1):
            for workers in (1, 2):
                configs.append((f"vio convert --png-compression {level} --workers {workers}",
                                [sys.executable, "-m", "vio_cli.cli", "convert", str(bag), "-o", str(tmp / "out"),
                                 "--calibration", calib[0], "--calibration", calib[1],
                                 "--png-compression", str(level), "--workers", str(workers)]))
        print(f"bag {size_mb:.0f} MB ({args.storage}); {os.cpu_count()} cores; medians of {args.repeat} run(s)")
        for name, cmd in configs:
            runs, written = [], 0
            for _ in range(args.repeat):
                shutil.rmtree(tmp / "out", ignore_errors=True)
                runs.append(timed(cmd))
                if (tmp / "out").exists():
                    written = sum(p.stat().st_size for p in (tmp / "out").rglob("*") if p.is_file())
            seconds = statistics.median(r[0] for r in runs)
            rss = runs[len(runs) // 2][1] or [0.0]
            at = [rss[min(len(rss) - 1, int(f * len(rss)))] for f in (0.1, 0.5, 0.9)]
            folder = f", folder {written / 1e6:.0f} MB" if written else ""
            print(f"{name}: {seconds:.1f} s, {size_mb / seconds:.0f} MB/s of bag; RSS at 10/50/90 % "
                  f"{at[0]:.0f}/{at[1]:.0f}/{at[2]:.0f} MB, peak {max(rss):.0f} MB{folder}")
        shutil.rmtree(tmp / "out", ignore_errors=True)
    print(f"command: python benchmarks/bench_bag.py --gb {args.gb} --storage {args.storage} --repeat {args.repeat}")


if __name__ == "__main__":
    main()
