"""``run_ros``: a scenario run for real on ROS 2 (rclpy, Fast DDS) on this machine.

1. The runner builds the simulator's runtime objects without running them (names, groups, QoS, the
   segments' time models with the simulator's seed streams, so the k-th instance of a callback burns
   the same sampled time live as simulated). It never imports rclpy itself.
2. It forks one OS process per scenario process and one for the sources. Each applies its affinity,
   niceness and scheduling policy (its DDS and executor threads inherit them), starts rclpy in a
   context of its own, creates its nodes (``rtsim.live.ros.process``) and waits until Fast DDS has
   discovered every publisher and subscription the graph has.
3. At the common start time the processes start spinning their real rclpy executors and the sources
   publish on an absolute schedule (rate, the simulator's jitter stream), each from a thread of its
   own, as a camera driver does.
4. After the duration, or on SIGINT, the sources stop, each executor is shut down (callbacks still
   running get a grace period), the processes write their last rows and the runner merges the part
   files into the ``rtsim-live`` trace that ``rtsim trace`` and ``rtsim validate`` read.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

from rtsim.engine.runtime import Simulation, stream_rng
from rtsim.errors import InputError
from rtsim.live import burners
from rtsim.live.ros.env import check_distro, pick_domain_id, ros_environment
from rtsim.live.runner import (
    LiveRun,
    _check_nice,
    _policy_now,
    _refuse_unsupported,
    _set_policy,
    _source_frames,
    _source_priority,
    _thread_count,
    build_live_stages,
    current_cpu,
    prepare_run,
    run_meta,
    stop_children,
    wait_for_end,
)
from rtsim.live.trace import EXTRA_COLUMNS, LIVE_COLUMNS, PartWriter, merge_parts
from rtsim.scenario.model import Scenario

STOP_GRACE_S = 2.0
DISCOVERY_S = 30.0
FLUSH_S = 0.2


def check_runnable(scenario: Scenario, file=None) -> str:
    """The installed distro the run uses; an InputError for what real ROS 2 here cannot run."""
    for proc in scenario.processes:
        if proc.runtime != "rclpy":
            raise InputError(f"process {proc.name} is rclcpp, and rclcpp does not install here (only rclpy "
                             "wheels do); run it with --emulate (rtsim's own emulation of the executors, not "
                             "real ROS 2) or make it runtime: rclpy", file=file, field=f"processes.{proc.name}.runtime")
        if proc.executor.kind == "static_single_threaded":
            raise InputError("rclpy has no static_single_threaded executor", file=file,
                             field=f"processes.{proc.name}.executor.kind")
    try:
        _refuse_unsupported(scenario)
    except InputError as exc:
        raise InputError(exc.reason, file=file, field=exc.field) from None
    return check_distro(scenario.distro, file)


def _child(sim: Simulation, index: int, allowed: list[int], trace_dir: Path, env: dict, nice: int,
           ready_q, start_ev, t0_value, stop_ev) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the runner coordinates the stop
    parent = os.getppid()
    os.environ.update(env)
    os.sched_setaffinity(0, allowed)
    if nice:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    proc = sim.processes[index]
    warning = _set_policy(proc.spec)
    burners.calibrate_nogil()
    stages = build_live_stages(sim.scenario, proc) if sim.scenario.meta.get("live") else {}
    from rtsim.live.ros.process import RosProcess

    parts = trace_dir / "parts"
    tw = PartWriter(parts / f"{index:02d}-{proc.name}.trace.csv", LIVE_COLUMNS)
    xw = PartWriter(parts / f"{index:02d}-{proc.name}.extra.csv", EXTRA_COLUMNS)
    rp = RosProcess(sim, proc, _thread_count(proc.spec, len(allowed)), stages)
    rp.record_init()
    tw.flush(rp.rows)
    missing = rp.wait_for_discovery(DISCOVERY_S)
    ready_q.put((index, os.getpid(), warning or missing, _policy_now(), bool(missing)))
    _run_until_stopped(rp.start, lambda: rp.stop(STOP_GRACE_S), start_ev, t0_value, stop_ev, parent,
                       lambda: (tw.flush(rp.rows), xw.flush(rp.extra)), lambda: rp.errors)
    if rp.errors:
        (parts / f"{index:02d}-{proc.name}.error").write_text("\n".join(rp.errors))
        os._exit(3)
    os._exit(0)


def _run_until_stopped(start, stop, start_ev, t0_value, stop_ev, parent, flush, errors) -> None:
    while not start_ev.wait(0.5):
        if os.getppid() != parent:  # the runner died: do not linger
            os._exit(1)
    if stop_ev.is_set():
        stop()
        flush()
        return
    t0 = t0_value.value
    while time.monotonic_ns() < t0:
        time.sleep(0.0005)
    start(t0)
    while not stop_ev.wait(FLUSH_S):
        flush()
        if os.getppid() != parent or errors():
            break
    stop()
    flush()


def _sources_child(sim: Simulation, allowed: list[int], trace_dir: Path, env: dict, nice: int, priority: int,
                   ready_q, start_ev, t0_value, stop_ev) -> None:
    """The sources: one rclpy node, one publisher and one publishing thread per source."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()
    os.environ.update(env)
    os.sched_setaffinity(0, allowed)
    if nice:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    policy_warning = None
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            policy_warning = "sources: SCHED_FIFO needs CAP_SYS_NICE; ran as SCHED_OTHER"
    frames = _source_frames(sim.scenario, sim.seed)
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rtsim.live.ros.messages import MessageFactory, make_tag
    from rtsim.live.ros.process import qos_profile

    msgs = MessageFactory()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("rtsim_sources", context=ctx, enable_rosout=False, start_parameter_services=False)
    sc = sim.scenario
    pubs = [node.create_publisher(msgs.type_for("bytes", frames=bool(frames)), s.topic, qos_profile(sc, s.topic))
            for s in sc.sources]
    rows: list[tuple] = []
    tw = PartWriter(trace_dir / "parts" / "zz-sources.trace.csv", LIVE_COLUMNS)
    deadline = time.monotonic() + DISCOVERY_S
    missing = None
    for s, pub in zip(sc.sources, pubs, strict=True):
        want = len(sim.subs_by_topic.get(s.topic, ()))
        while pub.get_subscription_count() < want and time.monotonic() < deadline:
            time.sleep(0.02)
        if pub.get_subscription_count() < want:
            missing = f"{s.topic}: {pub.get_subscription_count()} of {want} subscriptions discovered"
    ready_q.put(("sources", os.getpid(), policy_warning or missing, _policy_now(), bool(missing)))
    stop = threading.Event()
    threads: list[threading.Thread] = []

    def start(t0):
        for i, (s, pub) in enumerate(zip(sc.sources, pubs, strict=True)):
            th = threading.Thread(target=_source_loop, name=f"source:{s.name}", daemon=True,
                                  args=(sim, i, s, pub, msgs, make_tag, frames, t0, stop, rows))
            threads.append(th)
            th.start()

    def halt():
        stop.set()
        for th in threads:
            th.join(1.0)
        ctx.try_shutdown()

    _run_until_stopped(start, halt, start_ev, t0_value, stop_ev, parent, lambda: tw.flush(rows), lambda: [])
    os._exit(0)


def _source_loop(sim, index, src, pub, msgs, make_tag, frames, t0, stop, rows) -> None:
    period = 1e9 / src.rate_hz
    jitter = src.jitter_ms * 1e6
    rng = stream_rng(sim.seed, "source", src.name)
    nbytes = src.bytes or (sim.scenario.topic(src.topic).bytes or 0)
    chain = src.topic in sim.chain_topics
    pid, tid = os.getpid(), threading.get_native_id()
    k = 0
    while not stop.is_set():
        t = src.start_ms * 1e6 + k * period
        if jitter > 0:
            t += rng.uniform(-jitter, jitter)
        delay = (t0 + int(round(t)) - time.monotonic_ns()) / 1e9
        if delay > 0 and stop.wait(delay):
            break
        now = time.monotonic_ns()
        msg_id = (k + 1) * 1000 + index % 1000
        tag = make_tag(msg_id, {src.topic: (msg_id, now)} if chain else {})
        msg = msgs.frame(tag, frames[k % len(frames)]) if frames else msgs.image(tag, nbytes)
        rows.append((now, "publish", pid, tid, current_cpu(), f"source:{src.name}", None, None, src.topic, msg_id,
                     None, None, None))
        pub.publish(msg)
        k += 1


def _next_ready(ready_q, children, timeout_s: float):
    """The next process's ready report; an error naming a process that ended before it was ready, or
    none within ``timeout_s``."""
    import queue

    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return ready_q.get(timeout=0.5)
        except queue.Empty:
            dead = [p for p in children if p.exitcode not in (None, 0)]
            if dead:
                raise RuntimeError(f"live process {dead[0].name} ended before it was ready "
                                   f"(exit code {dead[0].exitcode})") from None
            if time.monotonic() > deadline:
                raise RuntimeError(f"the live processes were not ready within {timeout_s:.0f} s") from None


def add_drops(trace_dir: Path) -> int:
    """QoS drops, which the middleware does not report: a message a subscription never took although
    it took a later one on that topic (KEEP_LAST overwrote it, or best effort lost it). Appended to
    extra.csv; returns the count."""
    import csv

    ev = list(csv.DictReader((trace_dir / "trace.csv").open()))
    subs = {(r["node"], r["callback"]): r["topic"] for r in ev if r["event"] == "subscription_init"}
    published: dict[str, list[tuple[int, int]]] = {}
    for r in ev:
        if r["event"] == "publish":
            published.setdefault(r["topic"], []).append((int(r["time_ns"]), int(r["msg_id"])))
    taken: dict[tuple, set[int]] = {}
    for r in ev:
        if r["event"] == "take" and r["msg_id"]:
            taken.setdefault((r["node"], r["callback"]), set()).add(int(r["msg_id"]))
    drops = []
    for key, topic in subs.items():
        got = taken.get(key, set())
        pubs = published.get(topic, [])
        last = max((t for t, m in pubs if m in got), default=None)
        if last is None:
            continue
        drops += [("drop", t, topic, m, f"{key[0]}/{key[1]}", "", "") for t, m in pubs if t < last and m not in got]
    if drops:
        with (trace_dir / "extra.csv").open("a", newline="") as fh:
            w = csv.writer(fh)
            for d in drops:
                w.writerow(d)
    return len(drops)


def run_ros(scenario: Scenario, trace_dir: str | Path, *, cores: list[int] | None = None,
            duration_s: float | None = None, seed: int | None = None, base_dir: Path | None = None,
            progress: Callable[[float], None] | None = None, nice: int = 0, file=None,
            ros2_tracing: bool = False) -> LiveRun:
    """Run ``scenario`` on real ROS 2 and write its trace to ``trace_dir``. SIGINT stops it cleanly.
    ``ros2_tracing``: also record it with LTTng into ``trace_dir/ctf`` (rtsim.live.ros.tracing; its
    libraries must be loaded before rclpy is first imported in the process)."""
    if ros2_tracing:
        from rtsim.live.ros import tracing

        tracing.load(tracing.prepare(scenario.distro))
    distro = check_runnable(scenario, file)
    if nice:
        _check_nice(nice)
    cores, trace_dir, duration, sim = prepare_run(scenario, trace_dir, cores, duration_s, seed, base_dir)
    domain = pick_domain_id()
    env = ros_environment(domain)
    ctx = mp.get_context("fork")
    ready_q, start_ev, stop_ev = ctx.Queue(), ctx.Event(), ctx.Event()
    t0_value = ctx.Value("q", 0)
    children = []
    for i, proc in enumerate(sim.processes):
        allowed = [cores[k] for k in proc.spec.affinity] if proc.spec.affinity else list(cores)
        children.append(ctx.Process(target=_child, name=f"rtsim-ros:{proc.name}",
                                    args=(sim, i, allowed, trace_dir, env, nice, ready_q, start_ev, t0_value,
                                          stop_ev)))
    if scenario.sources:
        children.append(ctx.Process(target=_sources_child, name="rtsim-ros:sources",
                                    args=(sim, list(cores), trace_dir, env, nice, _source_priority(scenario),
                                          ready_q, start_ev, t0_value, stop_ev)))
    interrupted = False
    pids, policies, warnings, undiscovered = {}, {}, [], []
    stop_at = 0
    session = None
    if ros2_tracing:
        session = tracing.Session(trace_dir / "ctf")
        session.__enter__()
    try:
        for p in children:
            p.start()
        for _ in children:
            idx, pid, warning, policy, missing = _next_ready(ready_q, children, DISCOVERY_S + 90)
            pids[idx], policies[idx] = pid, policy
            if warning:
                (undiscovered if missing else warnings).append(warning)
        if undiscovered:
            raise InputError(f"Fast DDS did not discover the graph: {undiscovered[0]}", field="live")
        t0 = time.monotonic_ns() + 100_000_000
        t0_value.value = t0
        start_ev.set()
        wait_for_end(children, t0, duration, progress)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the flush
        try:
            stop_at = time.monotonic_ns()
            stop_ev.set()
            start_ev.set()
            stop_children(children, STOP_GRACE_S + 8)
        finally:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            if session is not None:
                try:
                    session.__exit__(None, None, None)
                except InputError as exc:  # the run's own trace is complete: say so and keep it
                    warnings.append(f"ros2_tracing: {exc.reason}")
    crashed = [p.name for p in children if p.exitcode not in (0, None) and p.exitcode != -signal.SIGTERM]
    t0 = t0_value.value
    from rtsim.live.ros.env import installed_version

    meta = run_meta(scenario, sim, cores, pids=pids, policies=policies,
                    source_policies=lambda _name: policies.get("sources", {}), t0=t0, stop_at=stop_at,
                    duration=duration, interrupted=interrupted, crashed=crashed,
                    transport="real ROS 2: rclpy over Fast DDS (its default transports between processes of one host)",
                    nice=nice, warnings=warnings)
    meta["ros"] = {"distro": distro, "rclpy": installed_version(distro), "rmw": env["RMW_IMPLEMENTATION"],
                   "domain_id": domain, "discovery": env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}
    if ros2_tracing:
        meta["ros"]["ros2_tracing"] = {"ctf": "ctf", "events": tracing.EVENTS, "contexts": list(tracing.CONTEXTS),
                                       "lttng_ust": " ".join(f"{k} {v}" for k, v in tracing.UST_PACKAGES.items())}
    merge_parts(trace_dir, meta)
    meta["drops"] = add_drops(trace_dir)
    extra = {"drops": meta["drops"]}
    if ros2_tracing:
        from rtsim.live.ros.tracecheck import agreement

        try:
            meta["ros2_tracing_agreement"] = extra["ros2_tracing_agreement"] = agreement(trace_dir)
        except (InputError, ValueError, KeyError) as exc:  # the CTF trace unreadable: the run stands
            reason = getattr(exc, "reason", None) or f"{type(exc).__name__}: {exc}"
            meta.setdefault("warnings", []).append(f"ros2_tracing: the CTF trace could not be checked: {reason}")
            extra["warnings"] = meta["warnings"]
    meta_file = trace_dir / "meta.json"
    meta_file.write_text(json.dumps({**json.loads(meta_file.read_text()), **extra}, indent=1))
    errors = [e for f in sorted((trace_dir / "parts").glob("*.error")) for e in f.read_text().splitlines()]
    if errors:
        raise InputError(f"a callback failed, the run stopped (trace up to then in {trace_dir}): {errors[0]}",
                         field="live")
    if crashed and not interrupted:
        raise RuntimeError(f"live processes ended abnormally: {', '.join(crashed)}")
    return LiveRun(trace_dir, interrupted, meta)
