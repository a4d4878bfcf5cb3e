"""Monte Carlo sweeps on every core: `vio paper fig9` with one worker and with the local pool, timed side
by side (issue 16: "at least 1.8x faster on 2 cores, identical results").

    python benchmarks/bench_sweep.py [--runs 50] [--quick] [--workers 2]

Each configuration runs in a fresh output folder (no item is skipped); the printed figures are the
wall times, their ratio, and whether fig9.csv and every run's item file are byte-identical.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run(out: Path, runs: int, quick: bool, workers: int) -> float:
    cmd = [sys.executable, "-m", "vio_cli.cli", "paper", "fig9", "-o", str(out), "--runs", str(runs),
           "--workers", str(workers)] + (["--quick"] if quick else [])
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=REPO)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--quick", action="store_true", help="20 s runs instead of the paper's full scenario")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        one = run(Path(tmp) / "one", args.runs, args.quick, 1)
        many = run(Path(tmp) / "many", args.runs, args.quick, args.workers)
        files = [p.relative_to(Path(tmp) / "one") for p in (Path(tmp) / "one").rglob("*") if p.is_file()
                 and p.suffix in (".csv", ".npz")]
        same = all((Path(tmp) / "one" / f).read_bytes() == (Path(tmp) / "many" / f).read_bytes() for f in files)
    print(f"vio paper fig9 --runs {args.runs}{' --quick' if args.quick else ''}: 1 worker {one:.1f} s, "
          f"{args.workers} workers {many:.1f} s, speed-up {one / many:.2f}x (target >= 1.8x on 2 cores); "
          f"{len(files)} result files byte-identical: {same}")
    print(f"command: python benchmarks/bench_sweep.py --runs {args.runs}{' --quick' if args.quick else ''} "
          f"--workers {args.workers}")


if __name__ == "__main__":
    main()
