"""Model fixes the live validation led to: background load, EEVDF placement, a thread keeping its core.

Timelines on one core with quantum 4 ms (q), a 10 ms callback every 50 ms:

    no background:            |cb 10|........................................|
    one background spinner:   |cb 4|bg 4|cb 4|bg 4|cb 2| -> 18 ms + waits: about 2x (fair share 1/2)
    two spinners:             |cb 4|bg 4|bg 4|cb 4|...  -> about 3x (fair share 1/3)
"""

from __future__ import annotations

import pytest

from rtsim.engine import simulate
from rtsim.live.calibrate import merge_calibration
from rtsim.platform import platform_from_dict
from rtsim.scenario.model import Scenario


def _scenario(background: float, segments: list[float], credit: float | None = 0.0) -> Scenario:
    return Scenario.model_validate({
        "name": "t",
        "platform": {"cores": 1, "background": {"threads_per_core": background},
                     "scheduler": {"quantum_ms": 4, "sleeper_credit_ms": credit}},
        "run": {"duration_s": 5},
        "processes": [{"name": "p", "nodes": [{"name": "n", "callbacks": [
            {"name": "c", "timer_ms": 50, "work": [{"ms": {"dist": "constant", "value": v}} for v in segments]}]}]}]})


def _exec_ms(sc: Scenario) -> float:
    return float(simulate(sc).callbacks["exec_ns"].mean() / 1e6)


@pytest.mark.parametrize(("threads", "stretch"), [(0, 1.0), (1, 2.0), (2, 3.0)])
def test_background_threads_take_their_fair_share(threads, stretch):
    # within one quantum of the fair-share wall time (the last slice of a burst may be whole or not)
    assert _exec_ms(_scenario(threads, [10.0])) == pytest.approx(10.0 * stretch, abs=4.0)


def test_consecutive_segments_keep_the_core_like_one_segment():
    # a callback's segments follow each other without a sleep: the thread keeps its core and slice
    one = _exec_ms(_scenario(1, [10.0]))
    four = _exec_ms(_scenario(1, [2.5, 2.5, 2.5, 2.5]))
    assert four == pytest.approx(one, abs=0.5)


def test_fractional_background_lies_between_the_whole_ones():
    lo, mid, hi = (_exec_ms(_scenario(m, [10.0])) for m in (1, 1.5, 2))
    assert lo < mid < hi


def test_classic_sleeper_credit_lets_a_waking_thread_run_ahead():
    # CFS's sleeper credit (None = one quantum) favours the waking callback over the spinner
    assert _exec_ms(_scenario(1, [10.0], credit=None)) < _exec_ms(_scenario(1, [10.0], credit=0.0))


def test_calibration_merges_into_a_valid_platform_with_provenance():
    calib = {"host": "h", "cores": [0, 1], "date": "d", "kernel": "6.18.0", "cpu_model": "cpu",
             "executor": {"wakeup_us": 20.0, "wait_us": 90.0, "dispatch_us": 4.0},
             "transport": {"inter_process": {"fixed_us": 35.0, "per_kib_us": 1.4},
                           "intra_process": {"fixed_us": 0.5, "per_kib_us": 0.0},
                           "serialize": {"fixed_us": 38.0, "per_kib_us": 0.27}},
             "scheduler": {"quantum_ms": 3.9, "sleeper_credit_ms": 0.0}}
    merged = merge_calibration({"name": "host", "cores": 2}, calib)
    plat = platform_from_dict(merged)
    assert plat.executor.rclpy_wait_us == 90.0 and plat.executor.wakeup_us == 20.0
    assert plat.transport.inter_process.us(1024) == pytest.approx(36.4)
    assert plat.transport.serialize_us("rclpy", "python_list", 1024) == pytest.approx(38.27)
    assert plat.scheduler.sleeper_credit_ms == 0.0
    for key in ("executor.wakeup_us", "transport.inter_process", "scheduler.quantum_ms"):
        assert plat.provenance[key].kind == "measured"


def _calib(**extra) -> dict:
    calib = {"host": "h", "cores": [0, 1], "date": "d", "kernel": "6.18.0", "cpu_model": "cpu",
             "executor": {"wakeup_us": 20.0, "wait_us": 90.0, "dispatch_us": 4.0},
             "transport": {"inter_process": {"fixed_us": 130.0, "per_kib_us": 0.9},
                           "intra_process": {"fixed_us": 0.5, "per_kib_us": 0.0},
                           "serialize": {"fixed_us": 68.0, "per_kib_us": 0.19},
                           "receive": {"fixed_us": 88.0, "per_kib_us": 0.27}},
             "scheduler": {"quantum_ms": 3.9, "sleeper_credit_ms": 0.0,
                           "wakeup_preemption": {"sleep_ms": 5.0, "n": 200, "late_median_us": 105.0,
                                                 "late_p90_us": 130.0, "fraction_waited": 0.01}}}
    for key, value in extra.items():
        calib["scheduler"]["wakeup_preemption"][key] = value
    return calib


def test_calibration_merges_the_receive_thread_and_measured_wakeup_preemption():
    plat = platform_from_dict(merge_calibration({"name": "host", "cores": 2}, _calib()))
    assert plat.transport.receive.us(1024) == pytest.approx(88.27)
    assert plat.transport.receive_gil is True  # the live runner's receiver is Python
    assert plat.scheduler.wakeup_granularity_ms == 0.0
    for key in ("transport.receive", "scheduler.wakeup_granularity_ms"):
        assert plat.provenance[key].kind == "measured"
    assert "1.0 % later than 1 ms" in plat.provenance["scheduler.wakeup_granularity_ms"].source
    assert plat.provenance["transport.receive_gil"].kind == "derived"


def test_calibration_keeps_the_hand_over_rules_and_their_provenance():
    src = {"kind": "measured", "source": "a perf sched trace"}
    base = {"name": "host", "cores": 2, "transport": {"local_handover": True},
            "scheduler": {"runqueues": "per_core", "handover_next": True, "protect_writer_slice": True},
            "provenance": {"transport.local_handover": src, "scheduler.handover_next": src,
                           "scheduler.protect_writer_slice": src}}
    plat = platform_from_dict(merge_calibration(base, _calib()))
    assert plat.transport.local_handover and plat.scheduler.handover_next and plat.scheduler.protect_writer_slice
    for key in ("transport.local_handover", "scheduler.handover_next", "scheduler.protect_writer_slice"):
        assert plat.provenance[key].source == "a perf sched trace"


def test_transport_rounds_are_medians_and_their_spread_is_in_the_provenance():
    from rtsim.live.calibrate import transport_spread

    rounds = [{"latency_us": [40.0, 60.0], "send_cpu_us": [20.0, 30.0], "receive_cpu_us": [30.0, 45.0]},
              {"latency_us": [44.0, 90.0], "send_cpu_us": [22.0, 50.0], "receive_cpu_us": [31.0, 68.0]},
              {"latency_us": [42.0, 75.0], "send_cpu_us": [21.0, 40.0], "receive_cpu_us": [32.0, 50.0]}]
    tr = {"sizes": [64, 65536], "latency_us": [42.0, 75.0], "send_cpu_us": [21.0, 40.0],
          "receive_cpu_us": [31.0, 50.0], "rounds": rounds}
    spread = transport_spread(tr)
    assert spread["latency_us"] == pytest.approx(0.4)  # (90 - 60) / 75, the larger of the two sizes
    assert spread["receive_cpu_us"] == pytest.approx(0.46)  # (68 - 45) / 50
    assert transport_spread({"sizes": [64], "latency_us": [1.0]}) is None  # one round: no spread
    calib = _calib()
    calib["raw"] = {"transport": tr}
    plat = platform_from_dict(merge_calibration({"name": "host", "cores": 2}, calib))
    assert "median of 3 rounds, which differed by up to 40 % at one size" in \
        plat.provenance["transport.inter_process"].source
    assert "up to 46 %" in plat.provenance["transport.receive"].source
    assert "rounds" not in platform_from_dict(merge_calibration({"name": "host", "cores": 2}, _calib())) \
        .provenance["transport.serialize"].source


def test_a_kernel_that_makes_a_waking_thread_wait_keeps_the_default_granularity():
    plat = platform_from_dict(merge_calibration({"name": "host", "cores": 2}, _calib(fraction_waited=0.9)))
    assert plat.scheduler.wakeup_granularity_ms == 1.0
    assert "scheduler.wakeup_granularity_ms" not in plat.provenance
    # recalibrating a file that had granularity 0 from an earlier kernel takes it back out
    earlier = merge_calibration({"name": "host", "cores": 2}, _calib())
    plat = platform_from_dict(merge_calibration(earlier, _calib(fraction_waited=0.9)))
    assert plat.scheduler.wakeup_granularity_ms == 1.0
    assert "scheduler.wakeup_granularity_ms" not in plat.provenance


def test_wakeup_preemption_is_measured_next_to_a_spinner():
    from rtsim.live.calibrate import measure_wakeup_preemption

    m = measure_wakeup_preemption(0, n=20, sleep_ms=2.0)
    assert m["n"] == 20 and 0.0 <= m["fraction_waited"] <= 1.0
    # a sleeper is late by at least the wake-up and at most a few time slices
    assert 0.0 < m["late_median_us"] < 50_000.0 and m["late_p90_us"] >= m["late_median_us"]


def _pack(bound, kernel=(0.5, 0.69, 0.72)):
    shares = [1.0 if bound is not None and u < bound else 0.0 for u in kernel]
    return {"cores": [0, 1], "spin_ms": 1.0, "sysctl": "15" if bound else None, "bound": bound,
            "points": [{"gap_ms": g, "wakeups": 300, "on_writer_core": s, "writer_util": u - 0.02, "kernel_util": u}
                       for g, s, u in zip((4.0, 0.9, 0.8), shares, kernel, strict=True)]}


def test_calibration_sets_the_measured_vcpu_packing_with_per_core_runqueues_only():
    calib = _calib()
    calib["scheduler"]["wake_pack"] = _pack(0.7)
    per_core = {"name": "host", "cores": 2, "scheduler": {"runqueues": "per_core"}}
    plat = platform_from_dict(merge_calibration(per_core, calib))
    assert plat.scheduler.wake_pack == 0.7
    src = plat.provenance["scheduler.wake_pack"].source
    assert plat.provenance["scheduler.wake_pack"].kind == "measured"
    assert "0.69: 100 %" in src and "0.72: 0 %" in src and "sched_vcpu_pack is 15" in src
    # global runqueues do not model it: not set, and the platform stays valid
    plat = platform_from_dict(merge_calibration({"name": "host", "cores": 2}, calib))
    assert plat.scheduler.wake_pack is None and "scheduler.wake_pack" not in plat.provenance
    # a kernel that does not pack: a bound merged before goes
    earlier = merge_calibration(per_core, calib)
    calib["scheduler"]["wake_pack"] = _pack(None)
    plat = platform_from_dict(merge_calibration(earlier, calib))
    assert plat.scheduler.wake_pack is None and "scheduler.wake_pack" not in plat.provenance


def test_the_packing_bound_lies_between_the_last_kept_and_the_first_left_utilisation():
    from rtsim.live.wake_pack import estimate_bound

    pts = [{"on_writer_core": s, "kernel_util": u, "writer_util": u - 0.03}
           for s, u in ((0.97, 0.35), (0.98, 0.67), (0.75, 0.70), (0.02, 0.72), (0.2, 0.77), (0.09, 1.0))]
    assert estimate_bound(pts) == 0.71  # midway between 0.70 and 0.72; the noise above ignored
    for p in pts:
        p["kernel_util"] = None  # no debugfs: the writer's CPU share
    assert estimate_bound(pts) == 0.68
    assert estimate_bound([{"on_writer_core": 0.1, "kernel_util": 0.3}, {"on_writer_core": 0.0, "kernel_util": 0.9}]) is None
    assert estimate_bound([{"on_writer_core": 0.9, "kernel_util": 0.5}, {"on_writer_core": 0.9, "kernel_util": 0.8}]) == 0.8


def test_the_packing_measurement_runs_on_two_cores():
    import os

    from rtsim.live.wake_pack import live_point

    if not {0, 1} <= os.sched_getaffinity(0):
        pytest.skip("needs CPUs 0 and 1")
    p = live_point(2.0, 30)
    assert p["wakeups"] == 30 and 0.0 <= p["on_writer_core"] <= 1.0
    # the writer spins 2 ms of every 4 ms or so (a 2 ms sleep between): its CPU share shows it
    assert 0.2 < p["writer_util"] < 0.75


def test_calibration_merges_the_cold_message_paths_and_takes_them_out_again():
    calib = _calib()
    calib["transport"]["cold"] = [{"after_ms": 3.0, "receive": 1.0, "serialize": 1.0, "latency": 1.0},
                                  {"after_ms": 25.0, "receive": 2.6, "serialize": 3.1, "latency": 2.4}]
    calib["raw"] = {"cold": {"sizes": [64, 65536], "n": 40, "rounds": 2}}
    merged = merge_calibration({"name": "host", "cores": 2}, calib)
    plat = platform_from_dict(merged)
    assert plat.transport.cold_factor("serialize", 30e6) == pytest.approx(3.1)
    assert plat.provenance["transport.cold"].kind == "measured"
    assert "25 ms: receive x2.60, send x3.10, latency x2.40" in plat.provenance["transport.cold"].source
    # a calibration without cold paths (an older one) leaves none behind, nor their provenance
    again = platform_from_dict(merge_calibration(merged, _calib()))
    assert again.transport.cold == [] and "transport.cold" not in again.provenance


def test_cold_paths_are_measured_against_the_warm_gap():
    from rtsim.live.calibrate import WARM_GAP_MS, measure_cold

    cold = measure_cold([0], n=6, rounds=1, sizes=[64], gaps_ms=(6.0,))
    assert [p["after_ms"] for p in cold["points"]] == [WARM_GAP_MS, 6.0]
    assert cold["points"][0] == {"after_ms": WARM_GAP_MS, "receive": 1.0, "serialize": 1.0, "latency": 1.0}
    assert all(cold["points"][1][k] > 0 for k in ("receive", "serialize", "latency"))
    assert cold["by_gap"]["6.0"]["latency_us"][0] > 0
    platform_from_dict({"transport": {"cold": cold["points"]}})  # a valid platform field as measured
