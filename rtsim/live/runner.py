"""The live runner: the scenario's processes as OS processes, its executors as threads, for real.

``run_live(scenario, trace_dir, cores=..., duration_s=...)``:

1. builds the simulator's runtime objects (``rtsim.engine.runtime.Simulation``) without running them:
   the callbacks, their order keys and groups, the QoS buffers and, above all, the segments' time
   models with the simulator's own seed streams, so the k-th instance of a callback burns the same
   sampled duration live as it does simulated;
2. forks one child per scenario process; each pins itself to its cores (``--cores``, or the subset
   the process's ``affinity`` names by index), starts a receiver thread, its executor's threads
   (``rtsim.live.executors``) and a trace flusher, then waits for the common start time;
3. runs the sources in the parent, one thread each, on an absolute schedule (rate, jitter from the
   simulator's source stream), publishing ``bytes``-sized payloads through the pipes;
4. stops after ``duration_s`` (or on SIGINT): sources first, then executors (running callbacks get a
   grace period to finish, then are abandoned and appear as starts without an end), then merges the
   per-process part files into the trace.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
import socket
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path

from rtsim.engine.runtime import CallbackRt, ProcessRt, Simulation
from rtsim.errors import InputError
from rtsim.live import burners
from rtsim.live.executors import make_live_executor
from rtsim.live.trace import EXTRA_COLUMNS, LIVE_COLUMNS, PartWriter, merge_parts
from rtsim.live.transport import LiveDelivery, LiveMessage, Outbox, receive_loop
from rtsim.live.work import do_work
from rtsim.scenario.model import Scenario

FLUSH_S = 0.2
STOP_GRACE_S = 2.0
SOURCE = -1  # writer index of the parent (the sources)

_libc = ctypes.CDLL(None, use_errno=True)
_sched_getcpu = _libc.sched_getcpu


def current_cpu() -> int:
    return int(_sched_getcpu())


class ProcessWorker:
    """Everything one live process holds: its handles, executor, transport ends and trace rows."""

    def __init__(self, sim: Simulation, proc: ProcessRt, cores: list[int], t0_ns: int, outbox: Outbox,
                 routes: dict[str, list], stopping: threading.Event, stages: dict | None = None):
        self.sim = sim
        self.proc = proc
        self.cores_default = len(cores)
        self.distro = sim.scenario.distro
        self.t0_ns = t0_ns
        self.outbox = outbox
        self.routes = routes  # topic -> [("local", CallbackRt) | ("pipe", dest index)]
        self.stopping = stopping
        self.stages = stages or {}
        self.lock = threading.Lock()
        self.cond = threading.Condition(self.lock)
        self.timer_cond = threading.Condition(self.lock)
        self.pid = os.getpid()
        self.rows: list[tuple] = []
        self.extra: list[tuple] = []
        self.errors: list[str] = []
        self.next_msg = 0
        self.msg_base = (proc.index + 1) * 10**9
        self.local_subs: dict[str, list[CallbackRt]] = {}
        for cb in proc.callbacks:
            if cb.topic is not None:
                self.local_subs.setdefault(cb.topic, []).append(cb)
        self.executor = make_live_executor(self)

    def now(self) -> int:
        """Nanoseconds since the run's start (the simulator's time base)."""
        return time.monotonic_ns() - self.t0_ns

    # -- trace rows -----------------------------------------------------------------------------

    def row(self, t, event, cb: CallbackRt | None = None, topic=None, msg_id=None, period_ns=None, depth=None,
            ready_ns=None, tid=None, cpu=None):
        self.rows.append((t, event, self.pid, tid, cpu, self.proc.name, cb.node if cb else None,
                          cb.name if cb else None, topic, msg_id, period_ns, depth, ready_ns))

    def record_init(self) -> None:
        t = time.monotonic_ns()
        seen = set()
        pub_topics: dict[str, set[str]] = {}
        for cb in self.proc.callbacks:
            if cb.node not in seen:
                seen.add(cb.node)
                self.rows.append((t, "node_init", self.pid, None, None, self.proc.name, cb.node, None, None, None,
                                  None, None, None))
            if cb.kind == "timer":
                self.row(t, "timer_init", cb, period_ns=cb.period_ns)
            else:
                self.row(t, "subscription_init", cb, topic=cb.topic, depth=cb.buffer.depth)
            for topic, _n, _p in cb.publishes:
                pub_topics.setdefault(topic, set()).add(cb.key)
        for cb in self.proc.callbacks:
            for topic, _n, _p in cb.publishes:
                self.row(t, "publisher_init", cb, topic=topic, depth=self.sim.scenario.topic(topic).depth)

    def record_take(self, cb: CallbackRt, d: LiveDelivery) -> None:
        self.row(time.monotonic_ns(), "take", cb, topic=d.msg.topic, msg_id=d.msg.msg_id,
                 tid=threading.get_native_id())

    # -- messages -------------------------------------------------------------------------------

    def deliver(self, msg: LiveMessage, now_ns: int, subs: list[CallbackRt] | None = None,
                via_middleware: bool = True) -> None:
        with self.lock:
            for sub in (self.local_subs.get(msg.topic, ()) if subs is None else subs):
                if via_middleware and sub.process is self.proc and self.proc.spec.intra_process and \
                        msg.publisher.split("#")[0] == self.proc.name:
                    continue  # this subscription got it intra-process already
                dropped = sub.buffer.push(LiveDelivery(msg, now_ns, via_middleware))
                if dropped is not None:
                    self.extra.append(("drop", now_ns, msg.topic, dropped.msg.msg_id, sub.key, None, None))
                self.executor.on_delivery(sub)

    def publish(self, cb: CallbackRt, topic: str, data, nbytes: int, origins: dict) -> None:
        now = time.monotonic_ns()
        self.next_msg += 1
        msg_id = self.msg_base + self.next_msg
        if topic in self.sim.chain_topics:
            origins = dict(origins)
            origins[topic] = (msg_id, now)
        msg = LiveMessage(msg_id, topic, now, nbytes, f"{self.proc.name}#{cb.key}", origins, data)
        self.row(now, "publish", cb, topic=topic, msg_id=msg_id, tid=threading.get_native_id())
        for kind, target in self.routes.get(topic, ()):
            if kind == "local":
                self.deliver(msg, time.monotonic_ns(), subs=[target], via_middleware=False)
            else:
                self.outbox.send(target, msg)

    # -- one callback instance ------------------------------------------------------------------

    def run_callback(self, cb: CallbackRt, delivery: LiveDelivery | None, ready_rel_ns: int) -> None:
        try:
            self._run_callback(cb, delivery, ready_rel_ns)
        except Exception as exc:  # a failing callback stops the run; the runner reports it
            self.errors.append(f"{cb.key}: {getattr(exc, 'reason', None) or f'{type(exc).__name__}: {exc}'}")
            self.stopping.set()

    def _run_callback(self, cb: CallbackRt, delivery: LiveDelivery | None, ready_rel_ns: int) -> None:
        tid = threading.get_native_id()
        start = time.monotonic_ns()
        self.row(start, "callback_start", cb, msg_id=delivery.msg.msg_id if delivery else None,
                 ready_ns=ready_rel_ns + self.t0_ns, tid=tid, cpu=current_cpu())
        msg = delivery.msg if delivery is not None else None
        data = msg.data if msg is not None else None
        cpu0 = time.thread_time_ns()
        outputs, staged, target = do_work(self.sim, cb, self.stages, data)
        origins = msg.origins if msg is not None else {}
        work_end = time.monotonic_ns()
        cpu1 = time.thread_time_ns()
        for topic, nbytes, _payload in cb.publishes:
            out = outputs if staged else bytes(nbytes)
            self.publish(cb, topic, out, nbytes, origins)
        end = time.monotonic_ns()
        self.row(end, "callback_end", cb, tid=tid, cpu=current_cpu())
        # what the instance cost: sampled CPU work, CPU used by the work, wall time of the work and
        # of the publishing. The CPU clock is not read after the publishing: a read enters the kernel,
        # which accounts this thread's run time there and may hand the core to a thread the publishing
        # just woke onto it (update_curr), so that this thread would wait, runnable, through its
        # executor's post-callback code; a real executor makes no such call.
        self.extra.append(("cost", end, None, target, cb.key, f"{cpu1 - cpu0} {end - work_end}",
                           work_end - start))
        for ch in self.sim.chains_by_key.get(cb.key, ()):
            o = origins.get(ch.from_topic)
            if o is not None and ch.completes(o, cb.key):
                self.extra.append(("chain", end, ch.from_topic, o[0], cb.key, ch.name, o[1]))


def _malloc() -> str:
    from rtsim.allocator import current

    return current()


def live_stage_config(scenario: Scenario) -> dict:
    """``meta.live`` of a scenario: ``{detector, genes | config, precision, scene, frames, threads}``."""
    cfg = dict(scenario.meta.get("live") or {})
    if "detector" not in cfg:
        raise InputError("meta.live needs 'detector' (bvae or of)", field="meta.live.detector")
    if "genes" not in cfg:
        from detectors.genes import PAPER_CONFIGS

        config = cfg.get("config", scenario.meta.get("config", "S"))
        try:
            cfg["genes"] = PAPER_CONFIGS[cfg["detector"]][config]
        except KeyError:
            raise InputError(f"no paper configuration {config!r} of detector {cfg['detector']!r}",
                             field="meta.live.config") from None
    cfg.setdefault("precision", "f32")
    cfg.setdefault("threads", 1)
    cfg.setdefault("scene", 0)
    cfg.setdefault("frames", 16)
    return cfg


def build_live_stages(scenario: Scenario, proc: ProcessRt) -> dict:
    """The real detector stages of ``proc``'s segments, by (callback key, segment index): a segment
    whose ``name`` is a stage's name (``bvae.encode``, ``of.flow``, ...) runs that stage instead of
    burning its sampled time. Each process builds its own (stateful) stages; weights are freshly
    initialised unless ``meta.live.model_dir`` names a trained model. PyTorch's and OpenCV's pools get
    ``meta.live.threads`` threads (1 by default, as the committed profiles were measured): left at its
    default, OpenCV sizes its pool by the cores the process may use, so on two cores the optical
    flow's resize, CLAHE and Farneback ran on two threads live and on one in the profile."""
    from detectors.stages import build_stages
    from rtsim.profiles.make import set_threads

    cfg = live_stage_config(scenario)
    import cv2
    import torch

    want = int(cfg["threads"])
    if (cv2.getNumThreads(), torch.get_num_threads()) != (want, want):  # not sized before the fork
        set_threads(want)
    model_dir = Path(cfg["model_dir"]) if cfg.get("model_dir") else None
    by_name = {st.name: st for st in build_stages(cfg["detector"], cfg["genes"], cfg["precision"], model_dir)}
    out = {}
    for cb in proc.callbacks:
        spec = next(c for _p, n, c in scenario.callbacks() if f"{n.name}/{c.name}" == cb.key)
        for i, seg in enumerate(spec.work):
            if seg.name in by_name:
                out[(cb.key, i)] = by_name[seg.name]
    return out


def _source_frames(scenario: Scenario, seed: int) -> list[bytes] | None:
    """JPEG camera frames for the sources when the scenario runs real detector stages."""
    if not scenario.meta.get("live"):
        return None
    from detectors.data import encode_jpeg, generate_run

    cfg = live_stage_config(scenario)
    return [encode_jpeg(f) for f in generate_run(int(cfg["scene"]), 0, int(cfg["frames"]), seed)]


def _frame_size_warnings(scenario: Scenario, frames: list[bytes]) -> list[str]:
    """A source whose ``bytes`` is far from the real frames' size: the live run sends the frames, a
    simulation of the scenario would cost messages of ``bytes``."""
    mean = sum(len(f) for f in frames) / len(frames)
    return [f"source {s.name}: publishes JPEG frames of {mean:.0f} bytes on average, the scenario says "
            f"bytes: {s.bytes or 0} (a simulation of it costs its messages at that size)"
            for s in scenario.sources if abs((s.bytes or 0) - mean) > 0.25 * mean]


def _set_policy(spec) -> str | None:
    if spec.policy != "fifo":
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(max(1, spec.priority)))
    except PermissionError:
        return f"process {spec.name}: SCHED_FIFO needs CAP_SYS_NICE; ran as SCHED_OTHER"
    return None


def _source_priority(scenario: Scenario) -> int:
    """The simulator's sources cost nothing and wait for nobody; live they are threads of the runner.
    Where a process runs SCHED_FIFO, the sources run SCHED_FIFO one priority above the highest, so
    that nothing the scenario ranks below them delays a publish (0: SCHED_OTHER, the run's niceness)."""
    prios = [p.priority for p in scenario.processes if p.policy == "fifo"]
    return min(99, max(prios) + 1) if prios else 0


def _policy_now() -> dict:
    """The calling thread's scheduling policy and priority as the kernel has them (the threads a
    process starts afterwards inherit them)."""
    fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
    return {"policy": "fifo" if fifo else "other", "priority": os.sched_getparam(0).sched_priority}


def _child_main(sim: Simulation, index: int, allowed: list[int], all_cores: list[int], trace_dir: Path,
                reader_conns: list[Connection], writer_conns: dict[int, Connection], routes: dict,
                ready_q, start_ev, t0_value, stop_ev, nice: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent coordinates the stop
    parent = os.getppid()
    os.sched_setaffinity(0, allowed)
    if nice:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    proc = sim.processes[index]
    warning = _set_policy(proc.spec)
    burners.calibrate_nogil()
    stages = build_live_stages(sim.scenario, proc) if sim.scenario.meta.get("live") else {}
    stopping = threading.Event()
    outbox = Outbox(writer_conns)
    parts = trace_dir / "parts"
    tw = PartWriter(parts / f"{index:02d}-{proc.name}.trace.csv", LIVE_COLUMNS)
    xw = PartWriter(parts / f"{index:02d}-{proc.name}.extra.csv", EXTRA_COLUMNS)
    worker = ProcessWorker(sim, proc, all_cores, 0, outbox, routes, stopping, stages)
    worker.record_init()
    tw.flush(worker.rows)
    ready_q.put((index, os.getpid(), warning, _policy_now()))
    while not start_ev.wait(0.5):
        if os.getppid() != parent:  # the runner died: do not linger
            os._exit(1)
    worker.t0_ns = t0_value.value
    while time.monotonic_ns() < worker.t0_ns:
        time.sleep(0.001)
    rx = threading.Thread(target=receive_loop, args=(reader_conns, lambda m, t: worker.deliver(m, t),
                                                     threading.Event()), daemon=True, name="receiver")
    rx.start()
    worker.executor.start()
    while not stop_ev.wait(FLUSH_S):
        tw.flush(worker.rows)
        xw.flush(worker.extra)
        if os.getppid() != parent or worker.errors:
            break
    stopping.set()
    with worker.lock:
        worker.cond.notify_all()
        worker.timer_cond.notify_all()
        if hasattr(worker.executor, "work_cond"):
            worker.executor.work_cond.notify_all()
    deadline = time.monotonic() + STOP_GRACE_S
    for th in worker.executor.threads:
        th.join(max(0.0, deadline - time.monotonic()))
    tw.flush(worker.rows)
    xw.flush(worker.extra)
    if worker.errors:
        (parts / f"{index:02d}-{proc.name}.error").write_text("\n".join(worker.errors))
        os._exit(3)
    os._exit(0)


class LiveRun:
    """Outcome of one live run."""

    def __init__(self, trace_dir: Path, interrupted: bool, meta: dict):
        self.trace_dir = trace_dir
        self.interrupted = interrupted
        self.meta = meta


def parse_cores(text: str | None) -> list[int]:
    if text is None:
        return sorted(os.sched_getaffinity(0))
    try:
        cores = [int(c) for c in text.split(",") if c.strip() != ""]
    except ValueError:
        raise InputError(f"not a list of core numbers: {text!r}", field="--cores") from None
    avail = os.sched_getaffinity(0)
    bad = [c for c in cores if c not in avail]
    if not cores or bad:
        raise InputError(f"cores {bad or text!r} are not available here (available: {sorted(avail)})", field="--cores")
    return cores


def _refuse_unsupported(scenario: Scenario) -> None:
    """What the live runner does not run yet: joins and chains beyond one source to a callback's end."""
    for proc in scenario.processes:
        for node in proc.nodes:
            if node.join:
                raise InputError("rtsim live does not run AND-joins yet",
                                 field=f"processes.{proc.name}.nodes.{node.name}.join")
    for ch in scenario.chains:
        if not isinstance(ch.from_, str) or ch.start_at != "publish" or ch.end_at != "callback_end":
            raise InputError("rtsim live measures chains from one source's publish to a callback's end only",
                             field=f"chains.{ch.name}")


def run_live(scenario: Scenario, trace_dir: str | Path, *, cores: list[int] | None = None,
             duration_s: float | None = None, seed: int | None = None, base_dir: Path | None = None,
             progress: Callable[[float], None] | None = None, probe_background: bool = True,
             nice: int = 0) -> LiveRun:
    """Run ``scenario`` for real and write its trace to ``trace_dir``. SIGINT stops it cleanly.

    ``nice`` (-20..19) is the niceness of every live process and of the sources; a negative one
    (root or CAP_SYS_NICE) keeps other programs on a shared machine from stretching the run.
    """
    if nice:
        _check_nice(nice)
    _refuse_unsupported(scenario)
    cores, trace_dir, duration, sim = prepare_run(scenario, trace_dir, cores, duration_s, seed, base_dir)
    ctx = mp.get_context("fork")
    n = len(sim.processes)
    # one pipe per (writer, reader) pair; writer SOURCE is the parent
    pipes = {(w, r): ctx.Pipe(duplex=False) for w in [SOURCE, *range(n)] for r in range(n)}
    routes_of: dict[int, dict[str, list]] = {}
    for w in [SOURCE, *range(n)]:
        routes: dict[str, list] = {}
        for topic, subs in sim.subs_by_topic.items():
            dests = []
            for sub in subs:
                if w >= 0 and sub.process.index == w and sim.processes[w].spec.intra_process:
                    dests.append(("local", sub))
                elif ("pipe", sub.process.index) not in dests:
                    dests.append(("pipe", sub.process.index))
            routes[topic] = dests
        routes_of[w] = routes
    ready_q, start_ev, stop_ev = ctx.Queue(), ctx.Event(), ctx.Event()
    t0_value = ctx.Value("q", 0)
    children = []
    for i, proc in enumerate(sim.processes):
        allowed = [cores[k] for k in proc.spec.affinity] if proc.spec.affinity else list(cores)
        readers = [pipes[(w, i)][0] for w in [SOURCE, *range(n)]]
        writers = {r: pipes[(i, r)][1] for r in range(n)}
        p = ctx.Process(target=_child_main, name=f"rtsim-live:{proc.name}",
                        args=(sim, i, allowed, cores, trace_dir, readers, writers, routes_of[i], ready_q,
                              start_ev, t0_value, stop_ev, nice))
        children.append(p)
    interrupted = False
    from rtsim.live.calibrate import measure_background

    old_affinity = os.sched_getaffinity(0)
    old_nice = os.getpriority(os.PRIO_PROCESS, 0)
    old_group_nice = _autogroup_nice()
    if nice:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
        _set_autogroup_nice(nice)
    bg_before = measure_background(cores) if probe_background else None
    pids, warnings, policies = {}, [], {}
    src_rows: list[tuple] = []
    src_policies: dict[str, dict] = {}  # each source thread's effective policy, for meta.json
    host0 = _host_cpu(cores)
    try:
        for p in children:
            p.start()
        for _ in children:
            idx, pid, warning, policy = ready_q.get(timeout=120)
            pids[idx] = pid
            policies[idx] = policy
            if warning:
                warnings.append(warning)
        # after the fork: OpenCV's thread pool must not be inherited by the children
        frames = _source_frames(scenario, sim.seed)
        if frames:
            warnings.extend(_frame_size_warnings(scenario, frames))
        os.sched_setaffinity(0, cores)
        t0 = time.monotonic_ns() + 50_000_000
        t0_value.value = t0
        start_ev.set()
        src_stop = threading.Event()
        outbox = Outbox({r: pipes[(SOURCE, r)][1] for r in range(n)})
        src_prio = _source_priority(scenario)
        src_threads = [threading.Thread(target=_source_loop, daemon=True, name=f"source:{s.name}",
                                        args=(sim, s, t0, outbox, routes_of[SOURCE], src_stop, src_rows, frames,
                                              src_prio, src_policies))
                       for s in scenario.sources]
        for th in src_threads:
            th.start()
        wait_for_end(children, t0, duration, progress)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the flush
            stop_at = time.monotonic_ns()
            if "src_stop" in locals():
                src_stop.set()
                for th in src_threads:
                    th.join(1.0)
            stop_ev.set()
            start_ev.set()
            stop_children(children, STOP_GRACE_S + 5)
        finally:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            os.sched_setaffinity(0, old_affinity)
    host1 = _host_cpu(cores)
    bg_after = measure_background(cores) if probe_background and not interrupted else None
    if nice:
        os.setpriority(os.PRIO_PROCESS, 0, old_nice)
        if old_group_nice is not None:
            _set_autogroup_nice(old_group_nice)
    crashed = [p.name for p in children if p.exitcode not in (0, None) and p.exitcode != -signal.SIGTERM]
    t0 = t0_value.value
    meta = run_meta(scenario, sim, cores, pids=pids, policies=policies,
                    source_policies=lambda name: src_policies.get(name, {}), t0=t0, stop_at=stop_at,
                    duration=duration, interrupted=interrupted, crashed=crashed,
                    transport="os pipes (one per process pair), pickled header + payload", nice=nice,
                    warnings=warnings)
    meta["background"] = {"before": bg_before, "after": bg_after, "threads_per_core": _mean_bg(bg_before, bg_after)}
    meta["host_cpu"] = _host_cpu_share(host0, host1, len(cores))
    src_writer = PartWriter(trace_dir / "parts" / "zz-sources.trace.csv", LIVE_COLUMNS)
    src_writer.flush(src_rows)
    merge_parts(trace_dir, meta)
    errors = [e for f in sorted((trace_dir / "parts").glob("*.error")) for e in f.read_text().splitlines()]
    if errors:
        raise InputError(f"a callback failed, the run stopped (trace up to then in {trace_dir}): {errors[0]}",
                         field="live")
    if crashed and not interrupted:
        raise RuntimeError(f"live processes ended abnormally: {', '.join(crashed)}")
    return LiveRun(trace_dir, interrupted, meta)


AUTOGROUP = Path("/proc/self/autogroup")


def _autogroup_nice() -> int | None:
    """The niceness of this session's scheduling group (Linux autogroup), None where there is none."""
    try:
        return int(AUTOGROUP.read_text().split("nice")[1])
    except (OSError, IndexError, ValueError):
        return None


def _set_autogroup_nice(nice: int) -> None:
    # With autogroup on, the kernel shares the CPU fairly between sessions first and only then by
    # the threads' niceness: a thread's nice does nothing against another session's programs.
    if _autogroup_nice() is None:
        return
    try:
        AUTOGROUP.write_text(str(nice))
    except OSError:
        pass


def _host_cpu(cores: list[int]) -> dict:
    """Busy and total jiffies of ``cores`` (/proc/stat) and this process's and its children's CPU seconds."""
    import resource

    busy = total = 0
    try:
        for line in Path("/proc/stat").read_text().splitlines():
            f = line.split()
            if f[0].startswith("cpu") and f[0][3:].isdigit() and int(f[0][3:]) in cores:
                v = [int(x) for x in f[1:9]]
                total += sum(v)
                busy += sum(v) - v[3] - v[4]
    except OSError:
        return {}
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"busy": busy, "total": total, "ours_s": me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime,
            "hz": os.sysconf("SC_CLK_TCK")}


def _host_cpu_share(a: dict, b: dict, ncores: int) -> dict | None:
    """How the run's cores were used: by this run's processes, by other programs, idle (fractions)."""
    if not a or not b or b["total"] <= a["total"]:
        return None
    total_s = (b["total"] - a["total"]) / a["hz"]
    busy_s = (b["busy"] - a["busy"]) / a["hz"]
    ours_s = b["ours_s"] - a["ours_s"]
    return {"ours": round(ours_s / total_s, 3), "others": round(max(0.0, busy_s - ours_s) / total_s, 3),
            "idle": round(1 - busy_s / total_s, 3)}


def _check_nice(nice: int) -> None:
    if not -20 <= nice <= 19:
        raise InputError(f"niceness must be in -20..19, got {nice}", field="--nice")
    if nice < 0 and os.geteuid() != 0:
        try:
            cur = os.getpriority(os.PRIO_PROCESS, 0)
            os.setpriority(os.PRIO_PROCESS, 0, nice)
            os.setpriority(os.PRIO_PROCESS, 0, cur)
        except PermissionError:
            raise InputError("a negative niceness needs root or CAP_SYS_NICE", field="--nice") from None


def _mean_bg(*probes) -> float | None:
    vals = [p["threads_per_core"] for p in probes if p is not None]
    return round(sum(vals) / len(vals), 3) if vals else None


def _thread_count(spec, ncores: int) -> int:
    if spec.executor.kind == "multi_threaded":
        return spec.executor.threads or ncores
    return 1


def prepare_run(scenario: Scenario, trace_dir, cores, duration_s, seed, base_dir):
    """What both runners start from: the cores, the trace folder emptied of old parts, the run's
    duration and the simulator's runtime objects (names, groups, the seeded time models)."""
    cores = cores or sorted(os.sched_getaffinity(0))
    trace_dir = Path(trace_dir)
    duration = float(duration_s if duration_s is not None else scenario.run.duration_s)
    sim = Simulation(scenario, seed=seed, duration_s=duration, base_dir=base_dir)
    for proc in sim.processes:
        for i in proc.spec.affinity or []:
            if i >= len(cores):
                raise InputError(f"affinity names core index {i}, but the run has {len(cores)} cores "
                                 f"({','.join(map(str, cores))})", field=f"processes.{proc.name}.affinity")
    trace_dir.mkdir(parents=True, exist_ok=True)
    for old in (trace_dir / "parts").glob("*"):
        old.unlink()
    if scenario.meta.get("live"):
        # the stages' thread pools sized here, before the processes fork: resizing OpenCV's pool in a
        # child forked after the parent had started it hangs (its worker threads are not in the child)
        from rtsim.profiles.make import set_threads

        set_threads(int(live_stage_config(scenario)["threads"]))
    return cores, trace_dir, duration, sim


def wait_for_end(children, t0: int, duration: float, progress: Callable[[float], None] | None) -> None:
    """Sleep until ``duration`` after ``t0`` (monotonic ns), reporting progress, or until a live process
    has ended."""
    end = t0 + int(duration * 1e9)
    while (now := time.monotonic_ns()) < end:
        time.sleep(min(0.1, (end - now) / 1e9))
        if progress is not None:
            progress(max(0.0, (time.monotonic_ns() - t0) / 1e9))
        if any(not p.is_alive() for p in children):
            break


def stop_children(children, grace_s: float) -> None:
    """Wait for each live process to end after the stop, ``grace_s`` at most, then terminate it."""
    for p in children:
        if p.pid is not None:
            p.join(grace_s)
            if p.is_alive():
                p.terminate()
                p.join(2)


def run_meta(scenario: Scenario, sim: Simulation, cores: list[int], *, pids: dict, policies: dict,
             source_policies: dict, t0: int, stop_at: int, duration: float, interrupted: bool, crashed: list,
             transport: str, nice: int, warnings: list) -> dict:
    """The fields of a live trace's meta.json that both runners write."""
    return {
        "clock": "CLOCK_MONOTONIC",
        "scenario": scenario.name,
        "hostname": socket.gethostname(),
        "cores": len(cores),
        "cores_list": cores,
        "processes": {
            p.spec.name: {"pid": pids.get(i), "runtime": p.spec.runtime, **policies.get(i, {}),
                          "executor": {"kind": p.spec.executor.kind, "threads": _thread_count(p.spec, len(cores))}}
            for i, p in enumerate(sim.processes)},
        "sources": {s.name: {"topic": s.topic, "rate_hz": s.rate_hz, "bytes": s.bytes, **source_policies(s.name)}
                    for s in scenario.sources},
        "chains": {c.name: {"from": c.from_, "to": c.to} for c in scenario.chains},
        "start_ns": t0,
        "stop_ns": stop_at if t0 else None,
        "duration_s": duration,
        "elapsed_s": (stop_at - t0) / 1e9 if t0 else 0.0,
        "warmup_s": scenario.run.warmup_s,
        "seed": sim.seed,
        "interrupted": interrupted,
        "crashed": crashed,
        "transport": transport,
        "nice": nice,
        "malloc": _malloc(),
        "load_average": list(os.getloadavg()),
        "warnings": warnings,
    }


def _source_loop(sim: Simulation, src, t0: int, outbox: Outbox, routes: dict, stop: threading.Event,
                 rows: list, frames: list[bytes] | None = None, priority: int = 0,
                 policies: dict | None = None) -> None:
    """A source on its own timer: absolute schedule, the simulator's jitter stream; ``priority`` > 0:
    as SCHED_FIFO at that priority. ``policies``: gets the thread's effective policy and priority
    under the source's name."""
    from rtsim.engine.runtime import stream_rng

    if priority:
        try:  # this thread only (Linux: pid 0 is the calling thread)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            pass  # the processes' own warning says FIFO was not permitted
    if policies is not None:
        policies[src.name] = _policy_now()
    period = 1e9 / src.rate_hz
    jitter = src.jitter_ms * 1e6
    rng = stream_rng(sim.seed, "source", src.name)
    nominal = src.start_ms * 1e6
    nbytes = src.bytes or (sim.scenario.topic(src.topic).bytes or 0)
    payload = os.urandom(nbytes)
    chain = src.topic in sim.chain_topics
    pid, tid = os.getpid(), threading.get_native_id()
    k = 0
    base = 0  # sources' msg ids: 1..
    while not stop.is_set():
        t = nominal + k * period
        if jitter > 0:
            t += rng.uniform(-jitter, jitter)
        target = t0 + int(round(t))
        delay = (target - time.monotonic_ns()) / 1e9
        if delay > 0 and stop.wait(delay):
            break
        now = time.monotonic_ns()
        base += 1
        msg_id = base * 1000 + (sim.scenario.sources.index(src) % 1000)
        origins = {src.topic: (msg_id, now)} if chain else {}
        data = frames[k % len(frames)] if frames else payload
        msg = LiveMessage(msg_id, src.topic, now, len(data), f"source:{src.name}", origins, data)
        rows.append((now, "publish", pid, tid, current_cpu(), f"source:{src.name}", None, None, src.topic, msg_id,
                     None, None, None))
        for kind, dest in routes.get(src.topic, ()):
            if kind == "pipe":
                outbox.send(dest, msg)
        k += 1
