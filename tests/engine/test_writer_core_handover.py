"""A receive thread that must share its writer's core (``transport.local_handover``,
``scheduler.handover_next``, ``scheduler.protect_writer_slice``).

Process ``a`` (pinned to core 0) sends ``/b`` and then ``/c`` at the end of its callback; ``b``'s
receive thread and executor are pinned to core 0 too, ``c``'s to core 1. Costs: serialise 50 us,
receive 100 us, one-way latency 300 us, executor wake-up 20 us; all processes are rclpy with a
Python receive thread (as rtsim's live runner has).

- Without the flags, ``b``'s receive thread works while ``a`` serialises and the message reaches
  ``b`` the rest of the latency (200 us) after it was sent.
- ``local_handover``: ``b``'s receive thread wakes when ``/b`` is sent and hands it over after its
  work less the 20 us it goes on for (80 us after the send); ``c``'s, on the idle core 1, is as before.
- ``handover_next``: ``b``'s executor then runs before ``a`` sends ``/c``; without it ``a`` gets its
  core back first.
- ``protect_writer_slice``: the receive thread preempts ``a`` only once ``a`` has run a base slice
  (1.4 ms on 2 cores) since it got the core or since the tick that renewed its slice.
"""

from __future__ import annotations

import numpy as np
import pytest
import simpy

from rtsim.engine.cpu import PerCoreScheduler, SimThread
from tests.engine.helpers import const, run

MS = 1_000_000

TICK_MS = 4.0
SLICE_MS = 1.4  # 0.70 ms x (1 + log2 2)


def _scenario(work_ms: float = 2.5, *, local: bool = False, next_: bool = False, protect: bool = False,
              start_ms: float = 0.3) -> dict:
    transport = {"inter_process": {"fixed_us": 300.0, "per_kib_us": 0.0},
                 "serialize": {"rclpy": {"fixed_us": 50.0, "per_kib_us": 0.0}},
                 "receive": {"fixed_us": 100.0, "per_kib_us": 0.0}, "receive_gil": True,
                 "local_handover": local}
    scheduler = {"runqueues": "per_core", "wakeup_granularity_ms": 0.0, "sleeper_credit_ms": 0.0,
                 "slices_at_ticks": True, "handover_next": next_, "protect_writer_slice": protect}
    proc = {"runtime": "rclpy", "executor": {"kind": "single_threaded"}}
    return {
        "name": "writer-core", "platform": {"cores": 2, "transport": transport, "scheduler": scheduler,
                                            "executor": {"wakeup_us": 20.0}},
        "run": {"duration_s": 1.0, "warmup_s": 0.1, "seed": 1},
        "sources": [{"name": "cam", "topic": "/in", "rate_hz": 10.0, "start_ms": start_ms}],
        "processes": [
            {**proc, "name": "a", "affinity": [0], "nodes": [{"name": "na", "callbacks": [
                {"name": "fwd", "subscribe": "/in", "work": [const(work_ms)],
                 "publish": [{"topic": "/b", "bytes": 64}, {"topic": "/c", "bytes": 64}]}]}]},
            {**proc, "name": "b", "affinity": [0], "nodes": [{"name": "nb", "callbacks": [
                {"name": "on_b", "subscribe": "/b", "work": [const(1.0)]}]}]},
            {**proc, "name": "c", "affinity": [1], "nodes": [{"name": "nc", "callbacks": [
                {"name": "on_c", "subscribe": "/c", "work": [const(1.0)]}]}]}],
    }


def _after_send_us(res, topic: str) -> np.ndarray:
    """Delivery minus publish (the end of the send), us, per message of ``topic``."""
    pub = res.publishes[res.publishes["topic"] == topic].set_index("msg_id")["publish_ns"]
    d = res.deliveries[(res.deliveries["topic"] == topic) & (res.deliveries["event"] == "delivered")]
    return (d["time_ns"].to_numpy() - pub.loc[d["msg_id"]].to_numpy()) / 1e3


def _frames(res):
    """Per callback of ``a``: (its start, its end, the start of the ``b`` callback that took its /b,
    the end of its send of /b)."""
    cbs = res.callbacks
    a = cbs[cbs["process"] == "a"].sort_values("start_ns")
    b = cbs[cbs["process"] == "b"].sort_values("start_ns")
    pub_b = np.sort(res.publishes[res.publishes["topic"] == "/b"]["publish_ns"].to_numpy())
    out = []
    for _, row in a.iterrows():
        later = b[b["start_ns"] > row["start_ns"]]
        sent = pub_b[(pub_b > row["start_ns"]) & (pub_b <= row["end_ns"])]
        if len(later) and len(sent):
            out.append((row["start_ns"], row["end_ns"], later["start_ns"].iloc[0], sent[0]))
    return out


def _receive_slices(res, process: str):
    s = res.slices
    return s[s["thread"] == f"{process}/receive"]


def test_without_the_flags_the_receive_thread_works_during_the_send_and_the_rest_follows():
    res = run(_scenario(), record_slices=True)
    assert np.median(_after_send_us(res, "/b")) == pytest.approx(200.0, abs=1.0)
    assert np.median(_after_send_us(res, "/c")) == pytest.approx(250.0, abs=1.0)
    pub_b = res.publishes[res.publishes["topic"] == "/b"]["publish_ns"].to_numpy()
    first = _receive_slices(res, "b")["start_ns"].to_numpy()
    assert np.all(first[: len(pub_b)] < pub_b)  # it woke as the send began


def test_local_handover_wakes_the_receiver_at_the_send_end_and_hands_over_without_the_rest():
    res = run(_scenario(local=True), record_slices=True)
    # 100 us of work less the 20 us it goes on for after waking the executor; it preempts a at once
    assert np.median(_after_send_us(res, "/b")) == pytest.approx(80.0, abs=1.0)
    # the receiver on the other, idle core is not local: it still works as the send of /c begins and
    # the message waits the rest of the latency (now 200 us after the send, which b's receive thread,
    # taking a's core before it, delays past the end of that work)
    assert np.median(_after_send_us(res, "/c")) == pytest.approx(200.0, abs=1.0)
    c_first = np.sort(_receive_slices(res, "c")["start_ns"].to_numpy())
    pub_c = np.sort(res.publishes[res.publishes["topic"] == "/c"]["publish_ns"].to_numpy())
    assert np.all(c_first[: len(pub_c)] < pub_c)
    pub_b = np.sort(res.publishes[res.publishes["topic"] == "/b"]["publish_ns"].to_numpy())
    starts = np.sort(_receive_slices(res, "b")["start_ns"].to_numpy())
    for t in pub_b:  # its first run of each message begins when the send has ended
        assert starts[np.searchsorted(starts, t - 1)] >= t


def test_with_local_handover_and_handover_next_the_executor_runs_before_the_writers_second_send():
    frames = _frames(run(_scenario(local=True, next_=True)))
    assert frames and all(b_start < a_end for _a0, a_end, b_start, _s in frames)


def _handover_timeline(handover_next: bool) -> dict:
    """On core 0: writer W (process a) runs 10 ms from 0; at 3 ms the receive thread R (process b),
    woken by W, preempts it for 0.1 ms and wakes executor E (process b), which arrives as R stops and
    whose virtual runtime is far ahead of W's (so CFS alone would resume W)."""
    env = simpy.Environment()
    cpu = PerCoreScheduler(env, 2, sleeper_credit_ns=0, record_slices=True, base_slice_ns=1_400_000,
                           tick_ns=4 * MS, wakeup_granularity_ns=0, quantum_ns=3 * MS,
                           handover_next=handover_next)
    w, r, e = SimThread("W", "a", (0,)), SimThread("R", "b", (0,)), SimThread("E", "b", (0,))
    r.hands_over = True
    e.vruntime = 50 * MS

    def writer():
        yield cpu.execute(w, 10 * MS, "W")

    def receiver():
        yield env.timeout(3 * MS)
        r.waker = w
        yield cpu.execute(r, MS // 10, "R")
        cpu.wake(e, r)
        env.process(executor())

    def executor():
        yield cpu.execute(e, MS, "E")

    env.process(writer())
    env.process(receiver())
    env.run()
    return {name: [(s.start_ns / MS, s.end_ns / MS) for s in cpu.slices if s.thread == name] for name in "WRE"}


def test_handover_next_gives_the_core_to_the_woken_executor_before_the_preempted_writer():
    on, off = _handover_timeline(True), _handover_timeline(False)
    assert on["R"] == off["R"] == [(3.0, 3.1)]
    assert on["E"] == [(3.1, 4.1)]
    assert on["W"] == [(0.0, 3.0), (4.1, 11.1)]
    assert off["W"][1][0] == 3.1  # without it the writer resumes first, until its quantum ends
    assert off["E"][0][0] == off["W"][1][1] > 3.1


@pytest.mark.parametrize("work_ms", [0.8, 2.5, 4.4, 6.0])
def test_protect_writer_slice_lets_the_writer_finish_within_a_fresh_slice(work_ms):
    res = run(_scenario(work_ms, local=True, next_=True, protect=True))
    frames = _frames(res)
    assert frames
    # a starts about 0.62 ms after a tick (the source at 0.3 ms past one, 300 us of latency, 20 us of
    # wake-up) and sends /b 50 us after its work: within its first slice (0.8), after it (2.5), within
    # the slice the tick at 4 ms renewed (4.4) and after that one (6.0)
    expected = {0.8: False, 2.5: True, 4.4: False, 6.0: True}[work_ms]
    tick, slice_ns = int(TICK_MS * 1e6), int(SLICE_MS * 1e6)
    for a_start, a_end, b_start, sent in frames:
        assert 0.55e6 < a_start % tick < 0.7e6
        next_tick = a_start - a_start % tick + tick  # the first renewal (a slice after a_start is before it)
        renewal = a_start if sent < next_tick else sent - sent % tick
        assert (sent >= renewal + slice_ns) == expected  # the case is the one meant
        assert (b_start < a_end) == expected, (work_ms, a_start, sent)


def test_the_flags_need_per_core_runqueues():
    from rtsim.errors import InputError
    from rtsim.platform import platform_from_dict

    for name in ("handover_next", "protect_writer_slice"):
        with pytest.raises(InputError) as err:
            platform_from_dict({"scheduler": {name: True}})
        assert name in str(err.value) and "per_core" in str(err.value)
