"""benchmarks/live_sched_trace.py: reading a perf scheduler trace beside a live trace.

A hand-written pair: process ``pre`` (pid 100, executor thread 101) and ``enc`` (pid 200, executor
201, receive thread 202); the measured window runs from 0.5 s after the first callback (t = 1000 s)
to the last callback (t = 1002 s). On cpu0, pre runs 1000.6-1000.7, enc's receive thread wakes onto
cpu0 and takes it at once, enc's executor follows, pre gets the core back at 1000.8 and sleeps at
1000.9; cpu0 idles until 1001.9, then runs pre to the end. cpu1 idles throughout, from a switch at
1000.55.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from benchmarks.live_sched_trace import analyse  # noqa: E402

PERF = """\
         python   100/101   [000]  1000.600000:       sched:sched_switch: prev_comm=swapper/0 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=python next_pid=101 next_prio=120
        swapper     0/0     [001]  1000.550000:       sched:sched_switch: prev_comm=python prev_pid=999 prev_prio=120 prev_state=S ==> next_comm=swapper/1 next_pid=0 next_prio=120
         python   100/101   [000]  1000.700000:       sched:sched_wakeup: comm=python pid=202 prio=120 target_cpu=000
         python   100/101   [000]  1000.700010:       sched:sched_switch: prev_comm=python prev_pid=101 prev_prio=120 prev_state=R ==> next_comm=python next_pid=202 next_prio=120
         python   200/202   [000]  1000.750000:       sched:sched_wakeup: comm=python pid=201 prio=120 target_cpu=000
         python   200/202   [000]  1000.750020:       sched:sched_switch: prev_comm=python prev_pid=202 prev_prio=120 prev_state=S ==> next_comm=python next_pid=201 next_prio=120
         python   200/201   [000]  1000.800000:       sched:sched_switch: prev_comm=python prev_pid=201 prev_prio=120 prev_state=S ==> next_comm=python next_pid=101 next_prio=120
         python   100/101   [000]  1000.900000:       sched:sched_switch: prev_comm=python prev_pid=101 prev_prio=120 prev_state=S ==> next_comm=swapper/0 next_pid=0 next_prio=120
        swapper     0/0     [000]  1001.900000:       sched:sched_switch: prev_comm=swapper/0 prev_pid=0 prev_prio=120 prev_state=R ==> next_comm=python next_pid=101 next_prio=120
"""


def _trace(folder: Path) -> None:
    t = folder / "trace"
    t.mkdir()
    (t / "meta.json").write_text(json.dumps({"processes": {"pre": {"pid": 100}, "enc": {"pid": 200}}}))
    rows = ["time_ns,event,pid,tid,cpu,process,node,callback,topic,msg_id,period_ns,depth,ready_ns",
            "1000000000000,callback_start,100,101,0,pre,pre,cb,/in,1,,,",
            "1000750030000,callback_start,200,201,0,enc,enc,cb,/x,2,,,",
            "1002000000000,callback_start,100,101,0,pre,pre,cb,/in,3,,,"]
    (t / "trace.csv").write_text("\n".join(rows) + "\n")
    (folder / "perf.txt").write_text(PERF)


def test_core_shares_and_wakeups_onto_a_busy_core(tmp_path):
    _trace(tmp_path)
    got = analyse(tmp_path)
    assert got["window_ms"] == pytest.approx(1500.0)
    cpu0 = got["cores"][0]
    assert cpu0["pre:exec"] == pytest.approx(0.3 / 1.5, rel=1e-3)  # and again from 1001.9 to the end
    assert cpu0["enc:receive"] == pytest.approx(0.05001 / 1.5, rel=1e-3)  # named from its pid
    assert cpu0["enc:exec"] == pytest.approx(0.04998 / 1.5, rel=1e-3)
    assert cpu0["idle"] == pytest.approx(1.0 / 1.5, rel=1e-3)
    assert got["cores"][1] == {"idle": pytest.approx(1.45 / 1.5)}  # from its one switch, at 1000.55
    # the receive thread woke onto pre's core and ran 10 us later: at once; the executor woke onto a
    # core its own receive thread held (not counted: the same process hands over)
    assert got["wakeups_onto_busy_core"] == {"enc:receive at once": 1, "enc:exec at once": 1}
    # pre waited runnable on cpu0 from 1000.70001 to 1000.8 while cpu1 idled
    assert got["idle_while_first_waits"][1] == pytest.approx(0.1 / 1.5, rel=1e-3)
    assert got["idle_while_first_waits"][0] == 0.0


def test_the_receive_threads_run_per_wake_up_and_around_its_hand_over(tmp_path):
    _trace(tmp_path)
    got = analyse(tmp_path)
    # enc's receive thread ran 1000.70001-1000.75002 in one burst and woke its executor at 1000.75
    assert got["receive_runs"] == {"enc": {"n": 1, "run_us": {q: pytest.approx(50010.0) for q in ("p10", "p50", "p90")}}}
    ho = got["receive_handover"]["enc"]
    assert ho["n"] == 1
    assert ho["before_us"]["p50"] == pytest.approx(49990.0)
    assert ho["after_us"]["p50"] == pytest.approx(20.0)
