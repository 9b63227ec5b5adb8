"""Smoke test of the benchmark runner (``python -m benchmarks --quick``): it runs and reports; speed is not tested."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(not (ROOT / "benchmarks" / "__main__.py").exists(), reason="benchmarks/ not in this checkout")
def test_quick_benchmarks_run_and_report(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="error")
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--quick", "--out", str(tmp_path)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = proc.stdout
    for heading in ("## sets", "### zonotope ops", "### constrained zonotope support (LP)", "## rpi",
                    "### mrpi_outer", "### order reduction", "## targets"):
        assert heading in out, heading
    assert "| median |" in out or "| median" in out
    assert "[bench]" in proc.stderr  # progress lines go to stderr

    payload = json.loads((tmp_path / "benchmarks.json").read_text())
    for key in ("machine", "suites", "targets", "quick", "durations_s"):
        assert key in payload, key
    assert payload["quick"] is True
    assert set(payload["suites"]) == {"sets", "rpi"}
    for key in ("python", "cpu_count", "packages"):
        assert key in payload["machine"], key
    mrpi = [r for r in payload["suites"]["rpi"] if r.get("table") == "mrpi_outer"]
    assert mrpi and all({"median_t", "p99_t", "max_t", "s", "alpha", "n_gens"} <= set(r) for r in mrpi)
    assert all(t["status"] in ("PASS", "FAIL") for t in payload["targets"])
    assert (tmp_path / "rpi_time_vs_dim.png").stat().st_size > 0


@pytest.mark.skipif(not (ROOT / "benchmarks" / "__main__.py").exists(), reason="benchmarks/ not in this checkout")
def test_bad_suite_name_is_refused(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--only", "nope", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert "unknown suite" in proc.stderr
