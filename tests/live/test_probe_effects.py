"""The live runner's own measurements must not change how the kernel schedules the work.

Reading a CPU-time clock enters the kernel, which accounts the reading thread's run time there
(update_curr) and may hand the core to a thread waiting on it. A real callback's code makes no such
call, so the runner reads that clock only where nothing it woke can be waiting: not after its
publishing, and only a few times during a burn.
"""

from __future__ import annotations

import multiprocessing as mp
import threading
import time
from pathlib import Path

from rtsim.engine.runtime import Simulation
from rtsim.live import burners
from rtsim.live.runner import ProcessWorker
from rtsim.live.transport import Outbox
from rtsim.scenario import load_scenario

HERE = Path(__file__).parent


def _reads_during(fn, monkeypatch) -> list[int]:
    """The times (monotonic ns) at which ``fn`` read this thread's CPU clock."""
    reads = []
    clock = time.thread_time_ns

    def counting():
        reads.append(time.monotonic_ns())
        return clock()

    monkeypatch.setattr(time, "thread_time_ns", counting)
    try:
        fn()
    finally:
        monkeypatch.setattr(time, "thread_time_ns", clock)
    return reads


def test_the_cpu_clock_is_not_read_after_a_callback_publishes(monkeypatch):
    sc = load_scenario(HERE / "data" / "two-callback.yaml")
    sim = Simulation(sc, seed=1)
    front = next(p for p in sim.processes if p.spec.name == "front")
    r, w = mp.get_context("fork").Pipe(duplex=False)
    worker = ProcessWorker(sim, front, [0], time.monotonic_ns(), Outbox({1: w}),
                           {"/mid": [("pipe", 1)]}, threading.Event())
    sends = []
    send = worker.outbox.send
    monkeypatch.setattr(worker.outbox, "send", lambda dest, msg: (sends.append(time.monotonic_ns()), send(dest, msg)))
    cb = front.callbacks[0]
    burners.calibrate_nogil()  # as each live process does before its run
    reads = _reads_during(lambda: worker.run_callback(cb, None, 0), monkeypatch)
    assert not worker.errors and len(sends) == 1 and r.poll(1.0)
    assert reads and max(reads) < sends[0]  # every read before the message left
    cost = [x for x in worker.extra if x[0] == "cost"]
    work_cpu, publish_ns = (int(v) for v in cost[0][5].split())
    # the 2 ms burn (its accuracy is test_burners' business) and the publishing's wall time
    assert 1_500_000 < work_cpu < 4_000_000 and 0 < publish_ns < 2_000_000


def test_the_gil_burner_reads_the_cpu_clock_a_few_times(monkeypatch):
    burners.burn_gil(1_000_000)  # measures its rate first
    reads = _reads_during(lambda: burners.burn_gil(2_000_000), monkeypatch)
    assert len(reads) <= 12  # reading it in the loop took hundreds
