"""Where the CPU went in one live study point, from the kernel's own scheduler trace, beside the simulation.

Runs one configuration of benchmarks/live_validation.py live (``rtsim live``'s runner) under
``perf record`` of the scheduler tracepoints (sched_switch, sched_wakeup, sched_migrate_task; all
CPUs, CLOCK_MONOTONIC, the clock of the live trace), names every thread from the live trace (a
process's executor thread, its receive thread, the source thread), and prints:

- per core, the share of the measured window each thread class ran and the share it idled, and how
  much of that idle time a preprocessing-like first process waited runnable on the other core;
- how often a waking thread took a busy core at once (the preemption the scheduler model must make);
- per subscribing process, how long its receive thread ran per wake-up, and before and after it woke
  the executor (the hand-overs the receive thread's own core logged: a wake-up onto an idle core is
  logged by that core), beside the platform's calibrated receive cost of the largest message it
  takes (an isolated measurement, and of another hour: on this host such costs moved 2-3x between
  hours, so compare with a calibration just before);
- the same configuration simulated (callback wait and execution time per process, core use).

    python benchmarks/live_sched_trace.py of chain-mt-pinned 2 130 [--out DIR] [--json FILE]

Needs ``perf`` and the right to trace the scheduler (root, or perf_event_paranoid <= -1 with tracefs
readable); says so and exits otherwise. Absolute numbers hold for this host and this hour only.
"""

from __future__ import annotations

import argparse
import collections
import csv
import json
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.live_validation import NICE, scenario  # noqa: E402
from rtsim.atomic_io import write_json_atomic  # noqa: E402

EVENTS = ("sched:sched_switch", "sched:sched_wakeup", "sched:sched_migrate_task")
LINE = re.compile(r"^\s*(.+?)\s+(\d+)/(\d+)\s+\[(\d+)\]\s+([\d.]+):\s+(\S+):\s+(.*)$")
SWITCH = re.compile(r"prev_pid=(\d+) .*prev_state=(\S+) ==> next_comm=.* next_pid=(\d+)")
WAKEUP = re.compile(r"pid=(\d+) .*target_cpu=(\d+)")


def record(detector: str, graph: str, cores: int, rate_hz: float, out: Path) -> None:
    """The live run under perf; leaves ``out/trace`` (the live trace) and ``out/perf.txt``."""
    from rtsim.live.runner import run_live

    sc = scenario(detector, graph, cores, rate_hz)
    cmd = ["perf", "record", "-a", "-k", "mono", "-q", "-o", str(out / "perf.data")]
    for ev in EVENTS:
        cmd += ["-e", ev]
    perf = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(1.0)
    if perf.poll() is not None:
        raise SystemExit(f"perf record failed: {perf.stderr.read().decode().strip()[:300]}")
    try:
        run = run_live(sc, out / "trace", cores=list(range(cores)), nice=NICE)
    finally:
        time.sleep(0.2)
        perf.send_signal(signal.SIGINT)
        perf.wait()
    if run.interrupted:
        raise KeyboardInterrupt
    with (out / "perf.txt").open("w") as fh:
        subprocess.run(["perf", "script", "-i", str(out / "perf.data"), "-F", "comm,pid,tid,cpu,time,event,trace"],
                       stdout=fh, stderr=subprocess.DEVNULL, check=True)


def thread_roles(trace_dir: Path) -> tuple[dict, dict, tuple[int, int]]:
    """tid -> "process:exec" / "source" from the live trace, pid -> process name, and the measured
    window (first callback + 0.5 s to the last callback, ns)."""
    meta = json.loads((trace_dir / "meta.json").read_text())
    pid2proc = {v["pid"]: k for k, v in meta["processes"].items()}
    role, starts = {}, []
    with (trace_dir / "trace.csv").open() as fh:
        for r in csv.DictReader(fh):
            if r["event"] == "callback_start":
                starts.append(int(r["time_ns"]))
            if not r["tid"]:
                continue
            if r["event"] == "callback_start":
                role[int(r["tid"])] = r["process"] + ":exec"
            elif r["process"].startswith("source"):
                role.setdefault(int(r["tid"]), "source")
    return role, pid2proc, (min(starts) + 500_000_000, max(starts))


def read_perf(path: Path) -> list[tuple]:
    events = []
    with path.open() as fh:
        for line in fh:
            m = LINE.match(line)
            if m:
                _comm, pid, tid, cpu, t, name, rest = m.groups()
                events.append((int(float(t) * 1e9), int(cpu), name, int(pid), int(tid), rest))
    return events


def analyse(out: Path) -> dict:
    role, pid2proc, (lo, hi) = thread_roles(out / "trace")
    events = read_perf(out / "perf.txt")
    tid2pid = {tid: pid for _t, _c, _n, pid, tid, _r in events}
    first = next((p for p in pid2proc.values()), None)

    def label(tid: int) -> str:
        if tid == 0:
            return "idle"
        if tid in role:
            return role[tid]
        pid = tid2pid.get(tid)
        return f"{pid2proc[pid]}:receive" if pid in pid2proc else "other"

    running: dict[int, tuple[int, int]] = {}
    waiting: dict[int, int] = {}  # runnable, not running: tid -> cpu
    busy = collections.defaultdict(float)
    idle_first_waits = collections.defaultdict(float)
    wakes = collections.Counter()
    pending: dict[int, tuple[int, int, int]] = {}  # woken onto a busy cpu: tid -> (t, cpu, curr)
    burst: dict[int, int] = collections.defaultdict(int)  # tid -> ns run since it last woke
    handed: dict[int, int] = {}  # receive thread -> ns it had run when it woke its executor
    handover = collections.defaultdict(lambda: {"before_us": [], "after_us": []})
    bursts = collections.defaultdict(list)  # process -> its receive thread's run (us) per wake-up
    last_t = None
    for t, cpu, name, _pid, tid, rest in events:
        if last_t is not None and lo <= t <= hi:
            for c, (cur, _s) in running.items():
                if cur == 0 and any(label(w) == f"{first}:exec" and wc != c for w, wc in waiting.items()):
                    idle_first_waits[c] += (t - last_t) / 1e6
        last_t = t
        if name == "sched:sched_switch":
            m = SWITCH.search(rest)
            prev, state, nxt = int(m.group(1)), m.group(2), int(m.group(3))
            if cpu in running and lo <= t <= hi:
                busy[(cpu, label(running[cpu][0]))] += (t - max(running[cpu][1], lo)) / 1e6
            if cpu in running and running[cpu][0] == prev:
                burst[prev] += t - running[cpu][1]
            if not state.startswith("R"):  # it sleeps: its burst ends
                ran = burst.pop(prev, 0)
                if lo <= t <= hi and label(prev).endswith(":receive"):
                    bursts[label(prev).split(":")[0]].append(ran / 1e3)
                if prev in handed:
                    handover[label(prev).split(":")[0]]["after_us"].append((ran - handed.pop(prev)) / 1e3)
            running[cpu] = (nxt, t)
            waiting.pop(nxt, None)
            if state.startswith("R") and prev != 0:
                waiting[prev] = cpu
            p = pending.pop(nxt, None)
            if p is not None and lo <= p[0] <= hi:
                wakes[(label(nxt), "at once" if (t - p[0]) < 200_000 else "waited")] += 1
        elif name == "sched:sched_wakeup":
            m = WAKEUP.search(rest)
            w, c = int(m.group(1)), int(m.group(2))
            waiting[w] = c
            cur = running.get(c, (0, 0))[0]
            if cur not in (0, w) and label(cur) != "other":
                pending[w] = (t, c, cur)
            proc = label(w).removesuffix(":exec")
            if lo <= t <= hi and label(tid) == f"{proc}:receive" and running.get(cpu, (None, 0))[0] == tid:
                handed[tid] = burst[tid] + t - running[cpu][1]  # the receive thread hands a message over
                handover[proc]["before_us"].append(handed[tid] / 1e3)
        elif name == "sched:sched_migrate_task":
            w = int(re.search(r"pid=(\d+)", rest).group(1))
            if w in waiting:
                waiting[w] = int(re.search(r"dest_cpu=(\d+)", rest).group(1))
    for cpu, (cur, since) in running.items():  # what each core ran at the end of the window
        if since < hi:
            busy[(cpu, label(cur))] += (hi - max(since, lo)) / 1e6
    span = (hi - lo) / 1e6
    cores = sorted({c for c, _ in busy})
    return {"window_ms": span, "window_start_ns": lo, "first_process": first,
            "cores": {c: {lab: v / span for (cc, lab), v in busy.items() if cc == c} for c in cores},
            "idle_while_first_waits": {c: idle_first_waits[c] / span for c in cores},
            "wakeups_onto_busy_core": {f"{k[0]} {k[1]}": n for k, n in sorted(wakes.items())},
            "receive_runs": {p: {"n": len(v), "run_us": _percentiles(v)} for p, v in sorted(bursts.items())},
            "receive_handover": {p: {"n": len(v["before_us"]), **{k: _percentiles(x) for k, x in v.items() if x}}
                                 for p, v in sorted(handover.items())}}


def _percentiles(vals: list[float]) -> dict[str, float]:
    return {q: float(x) for q, x in zip(("p10", "p50", "p90"), np.percentile(vals, [10, 50, 90]), strict=True)}


def live_callbacks(trace_dir: Path, t0: int) -> dict:
    rows = list(csv.DictReader((trace_dir / "trace.csv").open()))
    out = {}
    for proc in sorted({r["process"] for r in rows if r["event"] == "callback_start"}):
        st = [r for r in rows if r["process"] == proc and r["event"] == "callback_start"]
        en = [r for r in rows if r["process"] == proc and r["event"] == "callback_end"]
        n = min(len(st), len(en))
        keep = [k for k in range(n) if int(st[k]["time_ns"]) >= t0]
        out[proc] = {"wait_ms": float(np.mean([(int(st[k]["time_ns"]) - int(st[k]["ready_ns"])) / 1e6 for k in keep])),
                     "exec_ms": float(np.mean([(int(en[k]["time_ns"]) - int(st[k]["time_ns"])) / 1e6 for k in keep]))}
    return out


def simulated(detector: str, graph: str, cores: int, rate_hz: float) -> dict:
    from rtsim.engine import simulate

    res = simulate(scenario(detector, graph, cores, rate_hz))
    cb = res.measured_callbacks()
    procs = {p: {"wait_ms": float(((g["start_ns"] - g["ready_ns"]) / 1e6).mean()),
                 "exec_ms": float((g["exec_ns"] / 1e6).mean())} for p, g in cb.groupby("process")}
    return {"callbacks": procs, "core_use": [float(u) for u in res.core_utilisation],
            "output_hz": float(res.summary()["output_hz"])}


def calibrated_receive(sc) -> dict[str, float]:
    """Per subscribing process, the platform's receive CPU cost (us) of one message of the largest
    topic it takes (``transport.receive``; absent without receive threads)."""
    receive = sc.platform.transport.receive
    if receive is None:
        return {}
    sizes = {s.topic: s.bytes or 0 for s in sc.sources}
    for proc in sc.processes:
        for node in proc.nodes:
            for cb in node.callbacks:
                for pub in cb.publish:
                    sizes[pub.topic] = max(sizes.get(pub.topic, 0), pub.bytes or 0)
    out = {}
    for proc in sc.processes:
        taken = [sizes.get(cb.subscribe, 0) for node in proc.nodes for cb in node.callbacks if cb.subscribe]
        if taken:
            out[proc.name] = receive.us(max(taken))
    return out


def _fmt_pct(v: dict) -> str:
    return f"{v['p50']:.0f} us (p10-p90 {v['p10']:.0f}-{v['p90']:.0f})"


def _fmt_us(x: float | None) -> str:
    return "-" if x is None else f"{x:.0f} us"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("detector", choices=["bvae", "of"])
    ap.add_argument("graph", choices=["mono-st", "mono-mt", "chain-mt", "chain-mt-pinned"])
    ap.add_argument("cores", type=int)
    ap.add_argument("rate_hz", type=float)
    ap.add_argument("--out", type=Path, default=None, help="keep the traces here (default: a temporary folder)")
    ap.add_argument("--json", type=Path, default=None, help="write every number here")
    args = ap.parse_args()
    if shutil.which("perf") is None:
        raise SystemExit("live_sched_trace: perf is not installed (Debian: apt-get install linux-perf)")
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        print(f"live run of {args.detector} {args.graph} on {args.cores} core(s) at {args.rate_hz:g} Hz under perf "
              f"(traces in {out})", file=sys.stderr, flush=True)
        record(args.detector, args.graph, args.cores, args.rate_hz, out)
        found = analyse(out)
        found["live_callbacks"] = live_callbacks(out / "trace", found["window_start_ns"])
    found["simulated"] = simulated(args.detector, args.graph, args.cores, args.rate_hz)
    found["calibrated_receive_us"] = calibrated_receive(scenario(args.detector, args.graph, args.cores, args.rate_hz))
    print(f"{args.detector} {args.graph} {args.cores} core(s) at {args.rate_hz:g} Hz, "
          f"window {found['window_ms']:.0f} ms")
    for c, shares in found["cores"].items():
        parts = ", ".join(f"{k} {100 * v:.1f}%" for k, v in sorted(shares.items(), key=lambda kv: -kv[1]) if v >= 0.005)
        print(f"  live cpu{c}: {parts}; idle while {found['first_process']} waits on another core "
              f"{100 * found['idle_while_first_waits'][c]:.1f}%")
    print(f"  simulated core use: {', '.join(f'{100 * u:.1f}%' for u in found['simulated']['core_use'])}")
    print("  wake-ups onto a busy core (live): " +
          ", ".join(f"{k} {n}" for k, n in found["wakeups_onto_busy_core"].items()))
    for proc, runs in found["receive_runs"].items():
        ho = found["receive_handover"].get(proc, {"n": 0})
        parts = [f"{key.removesuffix('_us')} it {_fmt_pct(v)}" for key, v in ho.items() if key != "n"]
        print(f"  {proc}: its receive thread ran {_fmt_pct(runs['run_us'])} per wake-up ({runs['n']}); "
              f"calibrated receive cost {_fmt_us(found['calibrated_receive_us'].get(proc))}"
              + (f"; of the {ho['n']} hand-overs its own core logged, {', '.join(parts)}" if ho["n"] else ""))
    for proc, lv in found["live_callbacks"].items():
        sm = found["simulated"]["callbacks"].get(proc, {})
        print(f"  {proc}: wait live {lv['wait_ms']:.2f} ms / sim {sm.get('wait_ms', float('nan')):.2f}, "
              f"exec live {lv['exec_ms']:.2f} ms / sim {sm.get('exec_ms', float('nan')):.2f}")
    if args.json:
        write_json_atomic(args.json, found, indent=1)
        print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
