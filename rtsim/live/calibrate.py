"""Calibration: measure on this host what the simulator needs to know to predict a live run.

What is measured (each a median over repetitions, pinned to the given cores):

- ``wakeup_us``: from a ``threading.Condition.notify`` to the waiting thread running (the cost of a
  wake-up of an executor that sleeps in its wait set);
- ``transport.inter_process``: one-way latency of a message from the publisher's send to the
  subscriber's receiver thread, through the live transport (``rtsim.live.transport``), at sizes from
  64 B to 1 MiB (per size the median of three rounds, one with ``quick``), fitted as
  ``fixed_us + per_kib_us * KiB``; ``transport.serialize``: the publishing
  thread's CPU time for the send, fitted the same way (the simulator charges it to the callback);
  ``transport.receive``: the subscribing process's receiver thread's CPU time per message, fitted the
  same way (the simulator runs it on a receive thread of the subscriber, so that under load a
  delivery waits for a core as the live one does);
- ``transport.intra_process``: the direct hand-over inside one process;
- executor costs: a real live run of one single-threaded executor with four zero-work subscriptions
  on one topic; from its trace, the gap between two callbacks of one window is the dispatch cost and
  the delay from delivery to the first callback minus the wake-up and one dispatch is the wait cost
  (``*_wait_us``, ``*_dispatch_us``; the live executors are Python for both client libraries, so the
  rclcpp and rclpy costs are the same numbers);
- ``scheduler.quantum_ms``: how long a CPU-bound thread runs before the kernel switches to another
  one that shares its core (two spinning processes pinned to one core);
- ``scheduler.wakeup_granularity_ms``: whether a thread woken onto a core busy with a CPU-bound one
  runs at once (a sleeper's lateness past its timer next to a spinner); if it does, 0.

Fields of rules the engine no longer has (``transport.cold``, ``transport.receive_gil``,
``transport.local_handover``, ``scheduler.wake_pack``, ``handover_next``, ``protect_writer_slice``;
docs/executors.md, "Rules deleted") are taken out of a platform a calibration is merged into.

The result is a JSON document (``profiles/measurements/x86-dev-calibration.json``) with the
numbers, the raw medians and the conditions (host, cores, load average); :func:`merge_calibration`
writes its numbers with provenance into a platform descriptor mapping.
"""

from __future__ import annotations

import datetime as dt
import json
import multiprocessing as mp
import os
import platform as pyplatform
import socket
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

TRANSPORT_KEYS = ("latency_us", "send_cpu_us", "receive_cpu_us")
#: (section, field) of the platform fields of deleted rules, taken out when a calibration is merged
DELETED_FIELDS = [("transport", "cold"), ("transport", "receive_gil"), ("transport", "local_handover"),
                  ("scheduler", "wake_pack"), ("scheduler", "handover_next"), ("scheduler", "protect_writer_slice")]
SIZES = [64, 1024, 16 * 1024, 256 * 1024, 1024 * 1024]
WARM_GAP_MS = 3.0  # the pause between the messages of measure_transport


def _fit(sizes: list[int], us: list[float]) -> dict:
    """``fixed_us + per_kib_us * KiB`` by least relative error (so a 64 B message is fitted as well
    as a 1 MiB one)."""
    kib = np.asarray(sizes, float) / 1024.0
    y = np.asarray(us, float)
    slope, intercept = np.polyfit(kib, y, 1, w=1.0 / np.maximum(y, 1e-3))
    return {"fixed_us": round(max(0.0, float(intercept)), 3), "per_kib_us": round(max(0.0, float(slope)), 5)}


def measure_wakeup(cores: list[int], n: int = 200) -> float:
    """Median microseconds from notify to the woken thread running."""
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, cores)
    try:
        cond = threading.Condition()
        stamps: list[int] = []
        sent = [0]
        go = threading.Event()

        def waiter():
            with cond:
                go.set()
                for _ in range(n):
                    cond.wait()
                    stamps.append(time.monotonic_ns() - sent[0])

        th = threading.Thread(target=waiter, daemon=True)
        th.start()
        go.wait()
        for _ in range(n):
            time.sleep(0.002)
            with cond:
                sent[0] = time.monotonic_ns()
                cond.notify()
        th.join(5)
    finally:
        os.sched_setaffinity(0, old)
    return float(np.median(stamps)) / 1000.0


def _ipc_child(conn_in, conn_back, cores, n):
    os.sched_setaffinity(0, cores)
    from rtsim.live.transport import receive_loop

    got, cpu = [], []

    def deliver(msg, now):
        got.append(now - msg.publish_ns)
        cpu.append(time.thread_time_ns())
        if len(got) >= n:
            stop.set()

    stop = threading.Event()
    receive_loop([conn_in], deliver, stop)
    # the receiver thread's CPU time from one delivery to the next: one wait, read and hand-over
    conn_back.send((got, np.diff(cpu).tolist()))


def measure_transport(cores: list[int], sizes: list[int] = SIZES, n: int = 60, rounds: int = 1,
                      gap_ms: float = WARM_GAP_MS) -> dict:
    """One-way latency (us), the sender's CPU time (us) and the receiver thread's CPU time (us) per
    message size, through the live pipes, ``gap_ms`` between messages: per size the median over
    ``rounds`` rounds of ``n`` messages each (a round's figure is its median), with every round's
    figures under ``rounds`` (on a shared virtual machine they differ by tens of percent minutes
    apart)."""
    per_round = [_transport_round(cores, sizes, n, gap_ms) for _ in range(max(1, rounds))]
    out: dict = {"sizes": list(sizes)}
    for key in TRANSPORT_KEYS:
        out[key] = [float(np.median([r[key][i] for r in per_round])) for i in range(len(sizes))]
    if rounds > 1:
        out["rounds"] = per_round
    return out


def transport_spread(tr: dict) -> dict[str, float] | None:
    """Per quantity, the largest (max - min) / median over sizes of the rounds' figures; None with
    one round."""
    rounds = tr.get("rounds")
    if not rounds:
        return None
    out = {}
    for key in TRANSPORT_KEYS:
        spreads = []
        for i in range(len(tr["sizes"])):
            vals = [r[key][i] for r in rounds]
            med = float(np.median(vals))
            spreads.append((max(vals) - min(vals)) / med if med > 0 else 0.0)
        out[key] = round(max(spreads), 3)
    return out


def _transport_round(cores: list[int], sizes: list[int], n: int, gap_ms: float = WARM_GAP_MS) -> dict:
    from rtsim.live.transport import LiveMessage, Outbox

    ctx = mp.get_context("fork")
    out = {key: [] for key in TRANSPORT_KEYS}
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, cores)
    try:
        for size in sizes:
            r, w = ctx.Pipe(duplex=False)
            back_r, back_w = ctx.Pipe(duplex=False)
            p = ctx.Process(target=_ipc_child, args=(r, back_w, cores, n))
            p.start()
            outbox = Outbox({0: w})
            payload = os.urandom(size)
            cpu = []
            for k in range(n):
                time.sleep(gap_ms / 1000.0)
                c0 = time.thread_time_ns()
                outbox.send(0, LiveMessage(k, "/cal", time.monotonic_ns(), size, "cal", {}, payload))
                cpu.append(time.thread_time_ns() - c0)
            lat, rx_cpu = back_r.recv()
            p.join(5)
            out["latency_us"].append(float(np.median(lat)) / 1000.0)
            out["send_cpu_us"].append(float(np.median(cpu)) / 1000.0)
            out["receive_cpu_us"].append(float(np.median(rx_cpu)) / 1000.0)
    finally:
        os.sched_setaffinity(0, old)
    return out


def measure_intra(n: int = 2000) -> float:
    """Microseconds of a direct hand-over: a buffer push and a notify under the process lock."""
    from collections import deque

    cond = threading.Condition()
    q: deque = deque(maxlen=10)
    t0 = time.perf_counter_ns()
    for k in range(n):
        with cond:
            q.append(k)
            cond.notify_all()
    return (time.perf_counter_ns() - t0) / n / 1000.0


def _executor_scenario(rate_hz: float) -> dict:
    cbs = [{"name": f"s{i}", "subscribe": "/x", "work": []} for i in range(4)]
    return {"name": "calibrate-executor", "platform": {"cores": 1}, "run": {"duration_s": 2.0, "seed": 0},
            "sources": [{"name": "tick", "topic": "/x", "rate_hz": rate_hz, "bytes": 64}],
            "processes": [{"name": "p", "executor": {"kind": "single_threaded"},
                           "nodes": [{"name": "n", "callbacks": cbs}]}]}


def measure_executor(cores: list[int], duration_s: float = 2.0, wakeup_us: float = 0.0, nice: int = 0) -> dict:
    """Dispatch and wait costs (us) of the live single-threaded executor, from a real live run."""
    import pandas as pd

    from rtsim.live.runner import run_live
    from rtsim.scenario.model import Scenario

    sc = Scenario.model_validate(_executor_scenario(100.0))
    with tempfile.TemporaryDirectory() as tmp:
        run_live(sc, tmp, cores=cores[:1], duration_s=duration_s, nice=nice, probe_background=False)
        ev = pd.read_csv(Path(tmp) / "trace.csv")
    st = ev[ev["event"] == "callback_start"].sort_values("time_ns")
    en = ev[ev["event"] == "callback_end"].sort_values("time_ns")
    first, gaps = [], []
    for _msg, grp in st.groupby("ready_ns"):  # the four subscriptions of one delivery share a ready time
        times = grp["time_ns"].to_numpy()
        first.append(times[0] - grp["ready_ns"].iloc[0])
        for t in times[1:]:
            prev_end = en["time_ns"][en["time_ns"] <= t].max()
            gaps.append(t - prev_end)
    dispatch = float(np.median(gaps)) / 1000.0
    to_first = float(np.median(first)) / 1000.0
    return {"dispatch_us": round(dispatch, 2), "delivery_to_first_us": round(to_first, 2),
            "wait_us": round(max(0.0, to_first - wakeup_us - dispatch), 2), "windows": len(first)}


def _spinner(cores, seconds, q):
    os.sched_setaffinity(0, cores)
    runs = []
    t_end = time.monotonic_ns() + int(seconds * 1e9)
    last = start = time.monotonic_ns()
    while last < t_end:
        now = time.monotonic_ns()
        if now - last > 50_000:  # descheduled: a run ended at ``last``
            runs.append(last - start)
            start = now
        last = now
    q.put(runs)


def measure_quantum(core: int, seconds: float = 1.0) -> float:
    """Median ms a spinning process runs before another spinner on its core gets the CPU."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    ps = [ctx.Process(target=_spinner, args=([core], seconds, q)) for _ in range(2)]
    for p in ps:
        p.start()
    runs = [r for _ in ps for r in q.get(timeout=seconds + 10)]
    for p in ps:
        p.join()
    runs = [r for r in runs if r > 100_000]
    return float(np.median(runs)) / 1e6 if runs else 3.0


def _sleeper(core: int, sleep_s: float, n: int, q) -> None:
    os.sched_setaffinity(0, [core])
    late = []
    for _ in range(n):
        target = time.monotonic_ns() + int(sleep_s * 1e9)
        time.sleep(sleep_s)
        late.append(time.monotonic_ns() - target)
    q.put(late)


def measure_wakeup_preemption(core: int, n: int = 200, sleep_ms: float = 5.0) -> dict:
    """Does a thread woken onto a busy core run at once? A process sleeps ``sleep_ms`` ``n`` times on
    ``core`` while a CPU-bound process spins there; its lateness past each timer is the wake-up
    latency if it preempts the spinner, and about half a time slice if it waits for the slice to
    end. Returns the median lateness (us) and the fraction of wake-ups later than 1 ms."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    seconds = n * (sleep_ms + 0.5) / 1000.0 + 2.0
    spin = ctx.Process(target=_spinner, args=([core], seconds, ctx.Queue()))
    spin.start()
    time.sleep(0.05)
    sl = ctx.Process(target=_sleeper, args=(core, sleep_ms / 1000.0, n, q))
    sl.start()
    late = np.array(q.get(timeout=seconds + 10)) / 1000.0
    sl.join()
    spin.terminate()
    spin.join()
    return {"sleep_ms": sleep_ms, "n": n, "late_median_us": round(float(np.median(late)), 1),
            "late_p90_us": round(float(np.quantile(late, 0.9)), 1),
            "fraction_waited": round(float(np.mean(late > 1000.0)), 3)}


def calibrate_host(cores: list[int], *, quick: bool = False, nice: int = 0,
                   progress: Callable[[str], None] | None = None) -> dict:
    from rtsim.live.runner import _autogroup_nice, _check_nice, _set_autogroup_nice

    if nice:
        _check_nice(nice)
    old = (os.getpriority(os.PRIO_PROCESS, 0), _autogroup_nice())
    if nice:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
        _set_autogroup_nice(nice)
    try:
        out = _calibrate(cores, quick, nice, progress)
    finally:
        if nice:
            os.setpriority(os.PRIO_PROCESS, 0, old[0])
            if old[1] is not None:
                _set_autogroup_nice(old[1])
    return out


def _calibrate(cores, quick, nice, progress) -> dict:
    say = progress or (lambda s: None)
    load0 = os.getloadavg()
    say("wake-up latency")
    wakeup = measure_wakeup(cores, 60 if quick else 300)
    say("inter-process messages, 64 B to 1 MiB" + ("" if quick else ", three rounds"))
    tr = measure_transport(cores, n=15 if quick else 60, rounds=1 if quick else 3)
    say("intra-process hand-over")
    intra = measure_intra(500 if quick else 5000)
    say("executor overhead (a live run)")
    ex = measure_executor(cores, 1.0 if quick else 3.0, wakeup, nice)
    say("scheduler time slice")
    quantum = measure_quantum(cores[0], 0.5 if quick else 1.5)
    say("wake-up preemption")
    preempt = measure_wakeup_preemption(cores[0], 40 if quick else 200)
    inter = _fit(tr["sizes"], tr["latency_us"])
    ser = _fit(tr["sizes"], tr["send_cpu_us"])
    rx = _fit(tr["sizes"], tr["receive_cpu_us"])
    return {
        "what": "rtsim live runner costs on this host (rtsim calibrate)",
        "host": socket.gethostname(),
        "cpu_model": _cpu_model(),
        "kernel": pyplatform.release(),
        "python": pyplatform.python_version(),
        "cores": cores,
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "load_average_before": list(load0),
        "load_average_after": list(os.getloadavg()),
        "quick": quick,
        "nice": nice,
        "background": measure_background(cores),
        "executor": {"wakeup_us": round(wakeup, 2), "wait_us": ex["wait_us"], "dispatch_us": ex["dispatch_us"]},
        "transport": {"inter_process": inter, "intra_process": {"fixed_us": round(intra, 3), "per_kib_us": 0.0},
                      "serialize": ser, "receive": rx},
        "scheduler": {"quantum_ms": round(quantum, 3), "sleeper_credit_ms": _sleeper_credit_ms(),
                      "wakeup_preemption": preempt},
        "raw": {"transport": tr, "executor": ex},
    }


def _sleeper_credit_ms() -> float | None:
    """0 on EEVDF kernels (Linux 6.6 and later place a waking task by its lag, with no sleeper credit)."""
    try:
        major, minor = (int(x) for x in pyplatform.release().split(".")[:2])
    except ValueError:
        return None
    return 0.0 if (major, minor) >= (6, 6) else None


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return pyplatform.processor()


def write_calibration(result: dict, path: str | Path) -> Path:
    """Write ``result`` as JSON to ``path`` atomically (an interrupted write leaves the old file)."""
    from rtsim.atomic_io import atomic_open

    path = Path(path)
    with atomic_open(path) as fh:
        fh.write(json.dumps(result, indent=1) + "\n")
    return path


def merge_calibration(platform: dict, calib: dict, source: str = "profiles/measurements/x86-dev-calibration.json") -> dict:
    """A platform mapping with the calibrated executor, transport and scheduler fields (and provenance)."""
    out = json.loads(json.dumps(platform))  # deep copy
    ex, tr = calib["executor"], calib["transport"]
    when = f"rtsim calibrate on {calib['host']} cores {calib['cores']} at {calib['date']}"
    execu = out.setdefault("executor", {})
    execu["wakeup_us"] = ex["wakeup_us"]
    for lib in ("rclcpp", "rclpy"):
        execu[f"{lib}_wait_us"] = ex["wait_us"]
        execu[f"{lib}_dispatch_us"] = ex["dispatch_us"]
    t = out.setdefault("transport", {})
    t["inter_process"] = dict(tr["inter_process"])
    t["intra_process"] = dict(tr["intra_process"])
    t["serialize"] = {"rclcpp": dict(tr["serialize"]), "rclpy": dict(tr["serialize"])}
    t["deserialize"] = {}
    if tr.get("receive") is not None:  # calibrations before the receive thread was measured lack it
        t["receive"] = dict(tr["receive"])
    sched = out.setdefault("scheduler", {})
    prov = out.setdefault("provenance", {})
    for section, key in DELETED_FIELDS:  # rules the engine no longer has
        table_of = t if section == "transport" else sched
        table_of.pop(key, None)
        prov.pop(f"{section}.{key}", None)
    sched["quantum_ms"] = calib["scheduler"]["quantum_ms"]
    if calib["scheduler"].get("sleeper_credit_ms") is not None:
        sched["sleeper_credit_ms"] = calib["scheduler"]["sleeper_credit_ms"]
    preempt = calib["scheduler"].get("wakeup_preemption")
    preempts = preempt is not None and preempt["fraction_waited"] < 0.5  # a woken thread runs at once
    if preempts:
        sched["wakeup_granularity_ms"] = 0.0
    elif preempt is not None:  # waking threads wait here: back to the default, whatever was merged before
        sched.pop("wakeup_granularity_ms", None)
        prov.pop("scheduler.wakeup_granularity_ms", None)
    spread = transport_spread(calib.get("raw", {}).get("transport", {}))

    def rounds(key: str) -> str:  # how far apart the rounds the transport figures are medians of were
        if spread is None:
            return ""
        k = len(calib["raw"]["transport"]["rounds"])
        return f"; median of {k} rounds, which differed by up to {100 * spread[key]:.0f} % at one size"

    for key, what in [
        ("executor.wakeup_us", "median notify-to-running of a threading.Condition waiter"),
        ("executor.rclcpp_wait_us", "live single-threaded executor: delivery to first callback minus wake-up and dispatch"),
        ("executor.rclcpp_dispatch_us", "live single-threaded executor: gap between callbacks of one window"),
        ("executor.rclpy_wait_us", "as rclcpp_wait_us (the live executors are Python for both)"),
        ("executor.rclpy_dispatch_us", "as rclcpp_dispatch_us"),
        ("transport.inter_process", "live pipe transport, one-way latency 64 B..1 MiB, linear fit" + rounds("latency_us")),
        ("transport.intra_process", "live direct hand-over (buffer push + notify)"),
        ("transport.serialize", "publisher thread CPU time of a live pipe send, 64 B..1 MiB, linear fit"
         + rounds("send_cpu_us")),
        ("scheduler.quantum_ms", "median run length of two spinning processes sharing one core"),
    ]:
        prov[key] = {"kind": "measured", "source": f"{source}: {what} ({when})"}
    if tr.get("receive") is not None:
        prov["transport.receive"] = {"kind": "measured", "source": (
            f"{source}: live pipe transport, the subscribing process's receiver thread CPU time per message "
            f"(wait, read, decode, hand-over), 64 B..1 MiB, linear fit{rounds('receive_cpu_us')} ({when})")}
    if preempts:
        prov["scheduler.wakeup_granularity_ms"] = {"kind": "measured", "source": (
            f"{source}: a process sleeping {preempt['sleep_ms']} ms on a core where another spins ran "
            f"{preempt['late_median_us']} us (median, p90 {preempt['late_p90_us']}) after its timer, "
            f"{100 * preempt['fraction_waited']:.1f} % later than 1 ms: a waking thread preempts at once ({when})")}
    if "sleeper_credit_ms" in sched:
        prov["scheduler.sleeper_credit_ms"] = {
            "kind": "derived", "source": f"kernel {calib['kernel']} schedules with EEVDF (Linux >= 6.6): no sleeper credit"}
    return out


def merge_into_platform_file(calib: dict, path: str | Path, source: str | Path | None = None) -> Path:
    """Merge a calibration into a platform YAML file (created with this host's cores if missing);
    ``source``: the calibration file the provenance names (where ``rtsim calibrate -o`` wrote it)."""
    from rtsim.atomic_io import atomic_open
    from rtsim.safe_yaml import load_yaml_file

    path = Path(path)
    data = load_yaml_file(path) if path.exists() else None
    if data is not None and not isinstance(data, dict):
        from rtsim.errors import InputError

        raise InputError("a platform file must be a mapping", file=path)
    if not data:
        data = {"name": path.stem, "description": f"this host as the rtsim live runner sees it ({calib['cpu_model']})",
                "cores": len(calib["cores"]), "cpu": {"model": calib["cpu_model"], "speed": 1.0, "reference": "x86-dev"},
                "provenance": {"cores": {"kind": "measured", "source": f"rtsim calibrate --cores {calib['cores']}"},
                               "cpu.speed": {"kind": "measured", "source": "this host is the reference x86-dev machine"}}}
    merged = merge_calibration(data, calib) if source is None else merge_calibration(data, calib, source=str(source))
    with atomic_open(path) as fh:
        fh.write(yaml.safe_dump(merged, sort_keys=False))
    return path


def measure_background(cores: list[int], bursts: int = 8, burst_ms: float = 10.0) -> dict:
    """CPU-bound competitors per core from other programs, as ``platform.background`` means it.

    On each core a probe thread burns ``burst_ms`` of CPU time ``bursts`` times, sleeping as long
    between bursts; under fair sharing with ``m`` always-runnable threads a burst takes ``m + 1``
    times its CPU time in wall time, so ``m = wall / cpu - 1``.
    """
    from rtsim.live.burners import burn_nogil

    old = os.sched_getaffinity(0)
    per_core = {}
    try:
        for core in cores:
            os.sched_setaffinity(0, [core])
            ratios = []
            for _ in range(bursts):
                t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
                burn_nogil(int(burn_ms_to_ns(burst_ms)))
                ratios.append((time.perf_counter_ns() - t0) / max(1, time.thread_time_ns() - c0))
                time.sleep(burst_ms / 1000.0)
            per_core[core] = max(0.0, float(np.mean(ratios)) - 1.0)
    finally:
        os.sched_setaffinity(0, old)
    return {"threads_per_core": round(float(np.mean(list(per_core.values()))), 3),
            "per_core": {str(k): round(v, 3) for k, v in per_core.items()}}


def measure_occupancy(cores: list[int], seconds: float = 0.5) -> dict:
    """How busy other programs keep each core: the share of ``seconds`` it was not idle (/proc/stat:
    user, nice, system, irq, softirq, steal over all), taken while this program waits. Unlike
    :func:`measure_background` it does not depend on the weight of the one who measures."""
    def snap() -> dict[int, tuple[int, int]]:
        out = {}
        with open("/proc/stat") as fh:
            for line in fh:
                if line.startswith("cpu") and line[3:4].isdigit():
                    name, *vals = line.split()
                    v = [int(x) for x in vals[:8]]
                    out[int(name[3:])] = (sum(v), v[3] + v[4])
        return out

    a = snap()
    time.sleep(seconds)
    b = snap()
    per_core = {}
    for c in cores:
        if c in a and c in b and b[c][0] > a[c][0]:
            per_core[c] = 1.0 - (b[c][1] - a[c][1]) / (b[c][0] - a[c][0])
    mean = float(np.mean(list(per_core.values()))) if per_core else 0.0
    return {"busy": round(mean, 3), "per_core": {str(k): round(v, 3) for k, v in per_core.items()}}


def burn_ms_to_ns(ms: float) -> int:
    return int(ms * 1e6)
