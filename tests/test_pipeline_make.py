"""The Makefile's pattern pipeline: `make -j2 sequences` over a root of two simulated sequences."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(args, **kw):
    return subprocess.run(args, capture_output=True, text=True, cwd=REPO, **kw)


@pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")
def test_make_sequences_runs_each_sequence_then_reports(tmp_path):
    root, results = tmp_path / "root", tmp_path / "results"
    vio = [sys.executable, "-m", "vio_cli.cli"]
    for name, seed, preset in (("seqA", 1, "circle"), ("seqB", 2, "figure_eight")):
        res = _run(vio + ["simulate", "-o", str(root / name), "--duration", "5", "--seed", str(seed),
                          "--set", f"trajectory.preset={preset}"])
        assert res.returncode == 0, res.stderr[-2000:]
    make = ["make", "--no-print-directory", "-j2", "sequences", f"DATA_ROOT={root}", f"RESULTS={results}",
            "USE_DATASET_TRACKS=1", f"VIO={' '.join(vio)}"]
    res = _run(make)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    for name in ("seqA", "seqB"):
        assert (results / name / "evaluation" / "metrics.json").is_file()
    rows = (results / "report.md").read_text().splitlines()
    assert rows[0].startswith("| sequence | ATE [m] |")
    assert [r.split("|")[1].strip() for r in rows[2:]] == ["seqA", "seqB"]
    ate = [float(r.split("|")[2]) for r in rows[2:]]
    assert all(0 < a < 0.05 for a in ate)  # measured 0.016 and 0.010 m over ~5 m

    # nothing is stale: a second make re-runs no stage (only the report is rebuilt)
    stamps = {p: p.stat().st_mtime_ns for p in results.rglob("*") if p.is_file() and "report" not in p.name}
    res = _run(make)
    assert res.returncode == 0
    assert "vio optimize" not in res.stdout and "vio preintegrate" not in res.stdout
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
