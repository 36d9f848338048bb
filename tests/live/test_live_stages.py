"""The real detector stages a live run builds (rtsim.live.runner.build_live_stages)."""

from __future__ import annotations

from pathlib import Path

import cv2
import torch

from rtsim.engine import Simulation
from rtsim.live.runner import build_live_stages
from rtsim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent.parent


def test_live_stages_run_on_the_profiles_thread_count():
    before = (cv2.getNumThreads(), torch.get_num_threads())
    try:
        cv2.setNumThreads(2)
        torch.set_num_threads(2)
        sc = load_scenario(ROOT / "scenarios/paper/of/rpi-cpu/S-f32-mono-st-keep-last.yaml",
                           ["distro=jazzy", "meta.live={detector: of, precision: f32, frames: 4}"])
        sim = Simulation(sc)
        stages = build_live_stages(sc, sim.processes[0])
        assert {st.name for st in stages.values()} == {"of.preprocess", "of.flow", "of.encode_h", "of.encode_v",
                                                       "of.score"}
        # as the committed profiles were measured (--threads 1): OpenCV's pool too, not only PyTorch's
        assert (cv2.getNumThreads(), torch.get_num_threads()) == (1, 1)
        sc2 = load_scenario(ROOT / "scenarios/paper/of/rpi-cpu/S-f32-mono-st-keep-last.yaml",
                            ["distro=jazzy", "meta.live={detector: of, precision: f32, frames: 4, threads: 2}"])
        build_live_stages(sc2, Simulation(sc2).processes[0])
        assert (cv2.getNumThreads(), torch.get_num_threads()) == (2, 2)
    finally:
        cv2.setNumThreads(before[0])
        torch.set_num_threads(before[1])


def test_a_run_forked_after_opencv_started_its_pool_does_not_hang(tmp_path):
    # the parent has run OpenCV on two threads (its pool's workers exist here, not in a forked child);
    # the run sizes the pools before it forks, so the children need not resize them
    import numpy as np

    from rtsim.live.runner import run_live

    before = (cv2.getNumThreads(), torch.get_num_threads())
    try:
        cv2.setNumThreads(2)
        img = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
        for _ in range(5):
            cv2.GaussianBlur(cv2.resize(img, (320, 240)), (7, 7), 0)
        sc = load_scenario(ROOT / "tests/live/data/bvae-chain.yaml")
        run = run_live(sc, tmp_path / "t", cores=[0], duration_s=1.0)
        assert not run.interrupted and (tmp_path / "t" / "trace.csv").exists()
    finally:
        cv2.setNumThreads(before[0])
        torch.set_num_threads(before[1])
