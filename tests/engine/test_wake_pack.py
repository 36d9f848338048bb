"""vCPU packing (``scheduler.wake_pack``): a thread woken by another goes to the waker's core when
the waker is alone there and that core is little used, even while another core idles (measured on
this host's guest kernel: benchmarks/wake_pack.py). Hand-derived timelines, times in ms."""

from __future__ import annotations

import pytest
import simpy

from rtsim.engine.cpu import PerCoreScheduler, SimThread, make_cpu_scheduler
from rtsim.engine.locks import FifoLock
from rtsim.platform import Scheduler
from tests.engine.helpers import const, run

MS = 1_000_000


def scheduler(env, **kw):
    kw.setdefault("wakeup_granularity_ns", 50 * MS)  # no wake-up preemption
    return PerCoreScheduler(env, 2, quantum_ns=3 * MS, sleeper_credit_ns=0, record_slices=True, **kw)


def ran(cpu, name):
    return [(s.core, s.start_ns / MS, s.end_ns / MS) for s in cpu.slices if s.thread == name]


def woken_by_writer(writer_ms: float, *, queued: bool = False, waker: bool = True, **kw):
    """Writer X (pinned to core 0) runs ``writer_ms`` from time 0 and wakes reader P (previous core 0,
    free to use both) 1 ms before its end; P has 1 ms of work. With ``queued``, thread Q waits on
    core 0 behind X when P wakes. Core 1 idles throughout."""
    env = simpy.Environment()
    cpu = scheduler(env, **kw)
    x = SimThread("X", "x", (0,))
    p = SimThread("P", "p", (0, 1), last_core=0)
    cpu.execute(x, int(writer_ms * MS), "X")

    def wake():
        if queued:
            yield env.timeout(int((writer_ms - 1.5) * MS))
            cpu.execute(SimThread("Q", "q", (0,)), int(0.5 * MS), "Q")
            yield env.timeout(int(0.5 * MS))
        else:
            yield env.timeout(int((writer_ms - 1) * MS))
        if waker:
            p.waker = x
        cpu.execute(p, MS, "P")
    env.process(wake())
    env.run()
    return cpu


def test_a_thread_woken_by_a_little_used_writer_queues_on_the_writers_core():
    # X has run 5 ms of its life: utilisation 1 - 2^(-5/32) = 0.10. P queues behind X on core 0
    # (no preemption here) although core 1 idles, and runs when X ends at 5.
    cpu = woken_by_writer(5, wake_pack=0.7)
    assert ran(cpu, "P") == [(0, 5, 6)]
    assert cpu.packed == 1
    # without packing, or woken by no thread (a timer), it takes the idle core at once
    for cpu in (woken_by_writer(5), woken_by_writer(5, wake_pack=0.7, waker=False)):
        assert ran(cpu, "P") == [(1, 4, 5)]
        assert cpu.packed == 0


def test_a_busy_writers_core_or_a_waiter_there_sends_the_thread_to_the_idle_core():
    # X has run 60 ms when it wakes P: utilisation 1 - 2^(-60/32) = 0.73, above the bound
    cpu = woken_by_writer(61, wake_pack=0.7)
    assert ran(cpu, "P") == [(1, 60, 61)]
    assert ran(woken_by_writer(61, wake_pack=0.8), "P") == [(0, 61, 62)]
    # Q waits on core 0 when X wakes P: X is not alone there, no packing (Linux: nr_running > 1)
    cpu = woken_by_writer(5, wake_pack=0.7, queued=True)
    assert ran(cpu, "P") == [(1, 4, 5)]


def test_the_woken_threads_own_utilisation_counts():
    # X has run 20 ms (0.35); P ran 12 ms up to 8 ms before (0.23 then, 0.19 now): 0.54 in all
    def setup(bound):
        env = simpy.Environment()
        cpu = scheduler(env, wake_pack=bound)
        x, p = SimThread("X", "x", (0,)), SimThread("P", "p", (1,))
        cpu.execute(p, 12 * MS, "P")

        def later():
            yield env.timeout(20 * MS)
            p.allowed, p.waker = (0, 1), x
            cpu.execute(p, MS, "P")
        cpu.execute(x, 21 * MS, "X")
        env.process(later())
        env.run()
        return ran(cpu, "P")[-1]
    assert setup(0.6) == (0, 21, 22)
    assert setup(0.5) == (1, 20, 21)


def test_the_platform_sets_the_bound():
    env = simpy.Environment()
    assert make_cpu_scheduler(env, 2, Scheduler(runqueues="per_core", wake_pack=0.7)).wake_pack == 0.7
    assert make_cpu_scheduler(env, 2, Scheduler(runqueues="per_core")).wake_pack is None
    with pytest.raises(ValueError, match="wake_pack is modelled with runqueues: per_core only"):
        Scheduler(wake_pack=0.7)
    with pytest.raises(ValueError):
        Scheduler(runqueues="per_core", wake_pack=1.5)


def _forward(wake_pack):
    """Process a forwards each frame (1 ms of work) to process b over the transport's receive
    thread; the send (100 us) wakes b's receive thread while a's executor is still sending."""
    sched = {"runqueues": "per_core", "wakeup_granularity_ms": 0, "sleeper_credit_ms": 0}
    if wake_pack is not None:
        sched["wake_pack"] = wake_pack
    transport = {"inter_process": {"fixed_us": 200.0, "per_kib_us": 0.0},
                 "receive": {"fixed_us": 150.0, "per_kib_us": 0.0},
                 "serialize": {"rclcpp": {"fixed_us": 100.0, "per_kib_us": 0.0}}}
    return {"name": "fw", "platform": {"cores": 2, "transport": transport, "scheduler": sched},
            "run": {"duration_s": 2.0, "warmup_s": 0.2, "seed": 3},
            "sources": [{"name": "cam", "topic": "/in", "rate_hz": 50}],
            "processes": [
                {"name": "a", "nodes": [{"name": "na", "callbacks": [
                    {"name": "fwd", "subscribe": "/in", "work": [const(1.0)],
                     "publish": [{"topic": "/mid", "bytes": 1024}]}]}]},
                {"name": "b", "nodes": [{"name": "nb", "callbacks": [
                    {"name": "end", "subscribe": "/mid", "work": [const(1.0)]}]}]}]}


def test_a_publisher_wakes_the_subscribers_receive_thread_onto_its_own_core():
    def receive_on_publishers_core(res):
        """The share of receive runs on the core where the sending executor last started."""
        s = res.slices.sort_values("start_ns")
        fwd = s[s["thread"] == "a/executor"]
        recv = s[s["thread"] == "b/receive"]
        same = [fwd[fwd["start_ns"] <= r.start_ns].iloc[-1]["core"] == r.core for r in recv.itertuples()
                if (fwd["start_ns"] <= r.start_ns).any()]
        return sum(same) / len(same)
    packed = run(_forward(0.7), record_slices=True)
    assert receive_on_publishers_core(packed) == 1.0
    # without packing the receive thread starts on the idle core while a's executor sends
    assert receive_on_publishers_core(run(_forward(None), record_slices=True)) < 0.1
    # the same scenario and seed, the same run
    assert packed.callbacks.equals(run(_forward(0.7), record_slices=True).callbacks)


def test_an_uncontended_lock_is_taken_at_once():
    env = simpy.Environment()
    lock = FifoLock(env)
    assert lock.try_acquire("a") and lock.holder == "a"
    assert not lock.try_acquire("b")  # held
    ev = lock.acquire("b")
    lock.release()
    assert ev.triggered and lock.holder == "b"
    lock.acquire("c")
    lock.release()  # to c
    lock.release()
    assert lock.holder is None and lock.try_acquire("d")


def test_the_benchmarks_model_side_packs_below_the_bound_only():
    """benchmarks/wake_pack.py's model of its own loop (a writer busy 2 ms per cycle, then a gap):
    below the bound every counted wake-up stays on the writer's core, above it none."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from benchmarks.wake_pack import model_point

    sched = Scheduler(runqueues="per_core", wake_pack=0.7, wakeup_granularity_ms=0, sleeper_credit_ms=0)
    assert model_point(sched, 0.9, 300)["on_writer_core"] == 1.0  # the writer at 2/2.9 = 0.69
    assert model_point(sched, 0.8, 300)["on_writer_core"] == 0.0  # at 2/2.8 = 0.71
    assert model_point(Scheduler(runqueues="per_core"), 4.0, 300)["on_writer_core"] == 0.0  # no packing
