"""Cold message paths (``platform.transport.cold``): a thread that last received or sent long ago pays more.

With points (3 ms, x1) and (10 ms, x3), a receive thread that took its last message 20 ms before
works 3x the calibrated receive cost and the message arrives 3x the calibrated latency after its
publishing; one that took its last 2 ms before is warm. A callback that publishes twice pays the
cold send on the first only: the second follows the first at once.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtsim.errors import InputError
from rtsim.platform import Transport, platform_from_dict
from tests.engine.helpers import const, run

COLD = [{"after_ms": 3.0}, {"after_ms": 10.0, "receive": 3.0, "serialize": 3.0, "latency": 3.0}]


def test_the_factor_is_linear_between_points_from_one_at_zero():
    t = Transport(cold=[{"after_ms": 3.0}, {"after_ms": 8.0, "receive": 2.0}, {"after_ms": 25.0, "receive": 3.0}])
    got = [t.cold_factor("receive", ms * 1e6) for ms in (0.0, 1.5, 3.0, 5.5, 8.0, 16.5, 25.0, 100.0)]
    assert got == pytest.approx([1.0, 1.0, 1.0, 1.5, 2.0, 2.5, 3.0, 3.0])
    assert t.cold_factor("receive", math.inf) == 3.0  # never did it: cold
    assert t.cold_factor("latency", math.inf) == 1.0  # a group the points leave at 1
    assert Transport().cold_factor("receive", math.inf) == 1.0  # no points: always warm
    assert Transport(cold=[{"after_ms": 10.0, "serialize": 3.0}]).cold_factor("serialize", 5e6) == pytest.approx(2.0)


def test_points_out_of_order_are_a_clear_error():
    with pytest.raises(InputError) as err:
        platform_from_dict({"transport": {"cold": [{"after_ms": 8.0}, {"after_ms": 3.0}]}})
    assert err.value.field.startswith("platform.transport") and "after_ms must increase" in str(err.value)


def _pair(rate_hz: float, *, receive: bool, cold: list | None = COLD, sends: int = 1) -> dict:
    transport = {"inter_process": {"fixed_us": 200.0, "per_kib_us": 0.0}}
    if sends > 1:  # (a send before the receive thread's work would shorten the latency after publishing)
        transport["serialize"] = {"rclcpp": {"fixed_us": 100.0, "per_kib_us": 0.0}}
    if receive:
        transport["receive"] = {"fixed_us": 150.0, "per_kib_us": 0.0}
    if cold is not None:
        transport["cold"] = cold
    topics = [f"/mid{i}" for i in range(sends)]
    return {
        "name": "cold", "platform": {"cores": 2, "transport": transport, "scheduler": {"sleeper_credit_ms": 0.0}},
        "run": {"duration_s": 2.0, "warmup_s": 0.2, "seed": 3},
        "sources": [{"name": "cam", "topic": "/in", "rate_hz": rate_hz}],
        "processes": [
            {"name": "a", "nodes": [{"name": "na", "callbacks": [
                {"name": "fwd", "subscribe": "/in", "work": [const(0.2)],
                 "publish": [{"topic": t, "bytes": 1024} for t in topics]}]}]},
            {"name": "b", "nodes": [{"name": "nb", "callbacks": [
                {"name": f"end{i}", "subscribe": t, "work": [const(0.1)]} for i, t in enumerate(topics)]}]}],
    }


def _latency_us(res, topic: str = "/mid0") -> np.ndarray:
    pub = res.publishes[res.publishes["topic"] == topic].set_index("msg_id")["publish_ns"]
    d = res.deliveries[(res.deliveries["topic"] == topic) & (res.deliveries["event"] == "delivered")]
    return (d["time_ns"].to_numpy() - pub.loc[d["msg_id"]].to_numpy()) / 1e3


def _receive_cpu_us(res, process: str) -> float:
    th = res.threads[res.threads["thread"] == f"{process}/receive"]
    return float(th["cpu_ns"].iloc[0]) / 1e3


def test_a_receive_thread_idle_for_20_ms_works_and_delivers_at_the_cold_cost():
    warm = run(_pair(50.0, receive=True, cold=None))
    cold = run(_pair(50.0, receive=True))
    assert np.median(_latency_us(warm)) == pytest.approx(200.0, abs=0.01)
    assert np.median(_latency_us(cold)) == pytest.approx(600.0, abs=0.01)  # 150 us delay + 450 us of work
    n = len(cold.publishes[cold.publishes["topic"] == "/mid0"])
    assert _receive_cpu_us(cold, "b") == pytest.approx(3 * _receive_cpu_us(warm, "b"), rel=0.02)
    assert _receive_cpu_us(cold, "b") == pytest.approx(n * 450.0, rel=0.02)


def test_a_receive_thread_that_received_2_ms_before_stays_warm():
    res = run(_pair(500.0, receive=True))
    # the first message of the run finds it cold, the rest 2 ms apart (less the 150 us of work)
    assert np.median(_latency_us(res)) == pytest.approx(200.0, abs=0.01)
    assert _latency_us(res).max() > 200.0


def test_without_receive_threads_the_latency_of_each_subscribing_process_goes_cold():
    assert np.median(_latency_us(run(_pair(20.0, receive=False)))) == pytest.approx(600.0, abs=0.01)
    assert np.median(_latency_us(run(_pair(500.0, receive=False)))) == pytest.approx(200.0, abs=0.01)


def test_of_two_sends_in_a_row_only_the_first_is_cold():
    res = run(_pair(20.0, receive=False, sends=2))
    cb = res.callbacks[res.callbacks["key"] == "na/fwd"]
    exec_us = (cb["end_ns"] - cb["start_ns"]).to_numpy() / 1e3
    # 200 us of work, a cold send (300 us), a warm one right after (100 us)
    assert np.median(exec_us) == pytest.approx(600.0, abs=0.01)
    warm = run(_pair(20.0, receive=False, sends=2, cold=None))
    cbw = warm.callbacks[warm.callbacks["key"] == "na/fwd"]
    assert np.median((cbw["end_ns"] - cbw["start_ns"]).to_numpy() / 1e3) == pytest.approx(400.0, abs=0.01)
