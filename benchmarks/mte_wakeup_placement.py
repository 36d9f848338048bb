"""Where the kernel wakes rclpy's MultiThreadedExecutor workers, from the kernel's own scheduler events.

Runs a scenario live on real ROS 2 (``rtsim live``) while ftrace records ``sched_wakeup`` and
``sched_switch`` on the monotonic clock (the live trace's clock), then, for every callback instance,
looks at the wake-ups of the thread that ran it between the message's arrival (``ready_ns``) and the
callback's start: how many (each one is a signal of the interpreter lock's condition variable, or the
pool's queue, to a waiting thread) and whether the kernel put the thread on its waker's CPU or on
another one. A waiter on the spin thread's core gets the lock within a few of the spin thread's
releases, one on the other core can wait for thousands (docs/real-ros.md, "why it collapses").

Run (root; the machine's other load decides which cores are idle at a wake-up, so it is printed):

    python benchmarks/mte_wakeup_placement.py [SCENARIO] [--rate 6.857] [--duration 4] [--set K=V ...]

Default: the optical flow S's Mono-MT on two cores, as the study of record runs it. Needs tracefs
(mounted at /sys/kernel/tracing if it is not) and the ros extra.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
TRACEFS = Path("/sys/kernel/tracing")
LINE = re.compile(r"\s*(.+?)-(\d+)\s+\[(\d+)\]\s+\S+\s+([\d.]+): (\w+): (.*)")


def _tracefs() -> None:
    if not (TRACEFS / "trace").exists():
        subprocess.run(["mount", "-t", "tracefs", "nodev", str(TRACEFS)], check=True)


def _write(name: str, value: str) -> None:
    (TRACEFS / name).write_text(value)


def record(cmd: list[str], out: Path) -> None:
    _tracefs()
    _write("tracing_on", "0")
    _write("trace_clock", "mono")
    _write("buffer_size_kb", "16384")
    _write("set_event", "sched:sched_switch sched:sched_wakeup")
    _write("trace", "")
    _write("tracing_on", "1")
    try:
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    finally:
        _write("tracing_on", "0")
        out.write_text((TRACEFS / "trace").read_text())
        _write("set_event", "")


def wakeups(ftrace: Path) -> pd.DataFrame:
    rows = []
    for line in ftrace.read_text().splitlines():
        m = LINE.match(line)
        if not m or m.group(5) != "sched_wakeup":
            continue
        f = dict(re.findall(r"(\w+)=(\S+)", m.group(6)))
        rows.append((int(float(m.group(4)) * 1e9), int(f["pid"]), int(f["target_cpu"]), int(m.group(3))))
    return pd.DataFrame(rows, columns=["t", "tid", "target_cpu", "waker_cpu"])


def per_instance(trace: Path, wake: pd.DataFrame) -> pd.DataFrame:
    ev = pd.read_csv(trace / "trace.csv")
    starts = ev[(ev["event"] == "callback_start") & ev["ready_ns"].notna()]
    rows = []
    for r in starts.itertuples(index=False):
        w = wake[(wake["tid"] == r.tid) & (wake["t"] >= r.ready_ns) & (wake["t"] <= r.time_ns)]
        same = int((w["target_cpu"] == w["waker_cpu"]).sum())
        rows.append(((r.time_ns - r.ready_ns) / 1e6, len(w), same, len(w) - same))
    return pd.DataFrame(rows, columns=["ready_to_start_ms", "wakeups", "on_wakers_cpu", "on_another_cpu"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="scenarios/paper/of/rpi-cpu/S-f32-mono-mt-keep-last.yaml")
    ap.add_argument("--rate", type=float, default=6.857)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--set", dest="sets", action="append",
                    default=["distro=jazzy", "meta.live={detector: of, precision: f32, frames: 8}",
                             "platform=x86-dev-ros"])
    a = ap.parse_args()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="rtsim-mte-") as tmp:
        tmp = Path(tmp)
        cmd = [sys.executable, "-m", "rtsim", "live", a.scenario, "--trace-out", str(tmp / "t"),
               "--duration", str(a.duration), "--nice", "-20", "--set", f"sources.0.rate_hz={a.rate:g}"]
        for s in a.sets:
            cmd += ["--set", s]
        record(cmd, tmp / "ftrace.txt")
        d = per_instance(tmp / "t", wakeups(tmp / "ftrace.txt"))
        meta = json.loads((tmp / "t" / "meta.json").read_text())
    wk = d["wakeups"].sum()
    print(f"{a.scenario} at {a.rate:g} Hz for {a.duration:g} s; load average before {load_before[0]:.2f}, "
          f"during {meta['load_average'][0]:.2f}")
    print(f"callback instances {len(d)}; arrival to start: median {d['ready_to_start_ms'].median():.2f} ms, "
          f"p95 {np.percentile(d['ready_to_start_ms'], 95):.2f} ms, max {d['ready_to_start_ms'].max():.2f} ms")
    print(f"wake-ups of the running thread before its start: {wk} ({d['wakeups'].mean():.1f} per instance); "
          f"on the waker's CPU {d['on_wakers_cpu'].sum()}, on another CPU {d['on_another_cpu'].sum()}")
    long = d[d["ready_to_start_ms"] > 5]
    if len(long):
        print(f"instances that waited over 5 ms: {len(long)}; their wake-ups on another CPU: "
              f"{long['on_another_cpu'].sum()} of {long['wakeups'].sum()}")


if __name__ == "__main__":
    main()
