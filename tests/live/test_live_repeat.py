"""benchmarks/live_repeat.py: one study point run live, with the per-run diagnostics of its mode."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchmarks.live_repeat import run_once  # noqa: E402
from benchmarks.live_validation import scenario  # noqa: E402

CORES = sorted(os.sched_getaffinity(0))[:2]


@pytest.mark.skipif(len(CORES) < 2, reason="needs two cores")
def test_a_run_reports_its_latency_the_first_process_core_and_late_second_sends(monkeypatch):
    monkeypatch.setattr("benchmarks.live_repeat.NICE", 0)  # no privilege needed
    sc = scenario("of", "chain-mt-pinned", 2, 30.0)
    sc = sc.model_copy(update={"run": sc.run.model_copy(update={"duration_s": 1.5, "warmup_s": 0.3})})
    r = run_once(sc, CORES)
    # 30 Hz for 1.2 s after the warm-up: about 36 frames of 3 ms + 2 x 5 ms of work on 2 cores
    assert 9.0 < r["mean_ms"] <= r["p95_ms"] < 60.0
    assert 0.0 <= r["first_on_core0"] <= 1.0
    assert r["second_send_late"] is not None and 0.0 <= r["second_send_late"] <= 1.0
    mono = scenario("bvae", "mono-st", 2, 30.0)
    mono = mono.model_copy(update={"run": mono.run.model_copy(update={"duration_s": 1.0, "warmup_s": 0.2})})
    assert run_once(mono, CORES)["second_send_late"] is None  # one publish per callback: nothing to time
