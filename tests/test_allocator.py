"""glibc malloc's thresholds (rtsim/allocator.py): the settings, and ``--malloc steady`` end to end.

The end-to-end test profiles the beta-VAE original's stages in a fresh process: with the thresholds
fixed from the start its encoder reuses its buffers and makes no page fault per frame after the
warm-up (with glibc's dynamic thresholds it made 0 to 25,058 per frame here, depending on the
process's history).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from rtsim import allocator
from rtsim.errors import InputError

ROOT = Path(__file__).resolve().parent.parent


def test_settings_and_their_environment(monkeypatch):
    assert allocator.environment("default") == {}
    env = allocator.environment("steady")
    assert set(env) == {"MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"}
    for k in env:
        monkeypatch.delenv(k, raising=False)
    assert allocator.current() == "default"
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    assert allocator.current() == "steady"
    assert allocator.ensure("steady")["malloc"] == "steady"  # already in effect: no new start
    with pytest.raises(InputError) as exc:
        allocator.check("jemalloc")
    assert "steady" in exc.value.reason


def test_steady_profile_makes_no_page_faults_per_frame(tmp_path):
    out = tmp_path / "orig.csv"
    env = {k: v for k, v in __import__("os").environ.items() if not k.startswith("MALLOC_")}
    p = subprocess.run([sys.executable, "-m", "rtsim", "profile", "--detector", "bvae", "--config", "orig",
                        "--frames", "6", "--warmup", "3", "--gil-probe-frames", "0", "--threads", "1",
                        "--malloc", "steady", "-o", str(out)], capture_output=True, text=True, cwd=ROOT,
                       timeout=300, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    head = json.loads(out.read_text().splitlines()[0].split(" ", 2)[2])
    assert head["malloc"]["malloc"] == "steady"
    d = pd.read_csv(out, comment="#")
    enc = d[d["stage"] == "bvae.encode"]
    # the process's faults (getrusage): a stray page of another thread now and then, not the thousands
    # of a network whose buffers go back to the kernel every frame
    assert len(enc) == 6 and (enc["minor_faults"] <= 16).all(), enc["minor_faults"].tolist()
