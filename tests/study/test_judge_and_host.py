"""A study's onset verdict (live and simulated output compared at the same input, the top point), and the host's occupancy it records."""

from __future__ import annotations

import pytest

from rtsim.study.run import judge


def _pt(rate, live_out, sim_out, sim_in=None):
    return {"rate_hz": rate, "sim": {"mean_ms": 10.0, "p95_ms": 12.0, "output_hz": sim_out, "input_hz": sim_in or rate},
            "live": [{"mean_ms": 10.0, "p95_ms": 12.0, "output_hz": live_out, "input_hz": rate}]}


def test_the_onset_is_judged_at_the_top_points_input():
    # the rates were placed at a simulated onset of 160 Hz found at three times the input, where the
    # output had fallen further; at the top point (208 Hz in) the model gives 181 Hz, live 180
    entry = {"name": "c", "sim_onset_hz": 160.0, "live_onset_hz": 180.0,
             "points": [_pt(96, 96, 96), _pt(144, 144, 144), _pt(208, 180, 181)]}
    judge(entry)
    assert entry["sim_onset_at_top_hz"] == 181
    assert entry["onset_error"] == pytest.approx(1 / 180) and entry["onset_meets"]


def test_without_a_simulated_backlog_at_the_top_the_placing_onset_is_used():
    entry = {"name": "c", "sim_onset_hz": 250.0, "live_onset_hz": 180.0,
             "points": [_pt(96, 96, 96), _pt(208, 180, 208)]}
    judge(entry)
    assert entry["sim_onset_at_top_hz"] is None
    assert entry["onset_error"] == pytest.approx(70 / 180) and not entry["onset_meets"]


def test_occupancy_is_a_share_per_core():
    from rtsim.live.calibrate import measure_occupancy

    occ = measure_occupancy([0], seconds=0.2)
    assert 0.0 <= occ["busy"] <= 1.0 and set(occ["per_core"]) <= {"0"}
