"""Operating-system scheduling of simulated threads on the platform's cores.

Each core runs at most one job (a burst of CPU work of one thread) at a time. Threads have a policy:

- ``other`` (SCHED_OTHER, CFS-like): fair sharing. Waiting threads are ordered by virtual runtime;
  a thread that shares a core with waiters runs for at most one quantum, then yields to the waiter
  with the least virtual runtime. A waking thread gets a small bonus (as CFS places sleepers at
  ``min_vruntime - latency/2``) and preempts a running one whose virtual runtime is ahead of it by
  more than the wake-up granularity.
- ``fifo`` (SCHED_FIFO under PREEMPT_RT): fixed priorities 1-99, above every ``other`` thread. A
  higher priority preempts a lower one at once; equal priorities run to completion in FIFO order.

CPU affinity restricts the cores a thread may run on. Time is integer nanoseconds. The common
case, fewer runnable threads than cores, costs one SimPy timeout per job.

Two models of where waiting threads wait (``platform.scheduler.runqueues``):

- ``global`` (:class:`CpuScheduler`): one queue for the whole machine; whenever a core frees it runs
  the best waiter that may run there. Perfectly work-conserving: no core idles while work waits.
- ``per_core`` (:class:`PerCoreScheduler`): Linux's per-CPU runqueues. A waking thread goes to an
  idle core if one is allowed, else it queues on its previous core; a core picks only from its own
  queue; a core that goes idle pulls a waiter from the busiest other queue only if that waiter is not
  cache hot (it ran less than ``migration_cost`` ago), otherwise the waiter stays put until the
  periodic load balancing (every ``balance_interval``) finds it cold. A core can idle while work waits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import simpy


@dataclass(eq=False)
class SimThread:
    """A schedulable thread: identity, policy and accounting (its behaviour lives elsewhere)."""

    name: str
    process: str
    allowed: tuple[int, ...]
    policy: str = "other"
    priority: int = 0
    vruntime: int = 0
    last_core: int = -1
    cpu_ns: int = 0
    tid: int = 0
    #: when it last stopped running (ns); per_core: a queued thread is cache hot shortly after
    last_ran_ns: float = -math.inf

    @property
    def rank(self) -> int:
        """Scheduling rank: FIFO priorities 1-99 above all CFS threads (rank 0)."""
        return self.priority if self.policy == "fifo" else 0


@dataclass(eq=False)
class Job:
    thread: SimThread
    remaining: float  # ns of work left (math.inf for a spin that ends on cancel)
    done: simpy.Event
    core: int = -1
    started_at: int = 0
    version: int = 0
    slice_end: float = math.inf
    seq: int = 0
    label: str = ""
    #: per_core: the core whose queue holds it while it waits (RT_QUEUE: the real-time queue)
    queue: int = -1


@dataclass
class Slice:
    core: int
    thread: str
    process: str
    start_ns: int
    end_ns: int
    label: str


@dataclass
class CpuScheduler:
    env: simpy.Environment
    ncores: int
    quantum_ns: int = 3_000_000
    wakeup_granularity_ns: int = 1_000_000
    record_slices: bool = False
    sleeper_credit_ns: int | None = None  # None: one quantum
    running: list[Job | None] = field(init=False)
    waiting: list[Job] = field(init=False, default_factory=list)
    busy_ns: list[int] = field(init=False)
    #: per core: (thread, slice_end) of a job that just ended; kept for that thread until the end of
    #: the instant, so that a thread going on with more work (the next segment of its callback) keeps
    #: its core and its time slice instead of queueing behind the others as if it had slept
    reserved: list = field(init=False)
    slices: list[Slice] = field(init=False, default_factory=list)
    _seq: int = field(init=False, default=0)

    def __post_init__(self):
        self.running = [None] * self.ncores
        self.busy_ns = [0] * self.ncores
        self.reserved = [None] * self.ncores

    # -- public ---------------------------------------------------------------------------------

    def execute(self, thread: SimThread, work_ns: float, label: str = "") -> simpy.Event:
        """Run ``work_ns`` of CPU work on ``thread``; the returned event fires when it is done."""
        done = self.env.event()
        if work_ns <= 0:
            done.succeed()
            return done
        self._seq += 1
        job = Job(thread, float(work_ns), done, seq=self._seq, label=label)
        self._arrive(job)
        return done

    def spin(self, thread: SimThread, label: str = "spin") -> Job:
        """Occupy a core (busy-wait) until :meth:`cancel` is called."""
        self._seq += 1
        job = Job(thread, math.inf, self.env.event(), seq=self._seq, label=label)
        self._arrive(job)
        return job

    def cancel(self, job: Job) -> None:
        if job.core >= 0:
            core = job.core
            self._stop(job)
            self._dispatch(core)
        elif job in self.waiting:
            self.waiting.remove(job)

    def utilisation(self, elapsed_ns: int) -> list[float]:
        now = self.env.now
        busy = list(self.busy_ns)
        for c, job in enumerate(self.running):
            if job is not None:
                busy[c] += now - job.started_at
        return [b / elapsed_ns if elapsed_ns > 0 else 0.0 for b in busy]

    # -- internals ------------------------------------------------------------------------------

    def _arrive(self, job: Job) -> None:
        th = job.thread
        if th.policy == "other":
            credit = self.quantum_ns if self.sleeper_credit_ns is None else self.sleeper_credit_ns
            floor = self._min_vruntime() - credit
            if th.vruntime < floor:
                th.vruntime = floor
        for c in th.allowed:
            res = self.reserved[c]
            if res is not None and res[0] is th and self.running[c] is None:
                self.reserved[c] = None
                self._start(job, c, slice_end=res[1])
                return
        idle = [c for c in th.allowed if self.running[c] is None and self.reserved[c] is None]
        if idle:
            core = th.last_core if th.last_core in idle else idle[0]
            self._start(job, core)
            return
        victim = self._victim_for(job)
        if victim is not None:
            core = victim.core
            self._stop(victim)
            self._enqueue(victim, front=victim.thread.rank > 0)
            self._start(job, core)
            return
        self._enqueue(job)
        if th.policy == "other":
            for c in th.allowed:
                cur = self.running[c]
                if cur is not None and cur.thread.rank == 0 and cur.slice_end == math.inf:
                    self._arm_slice(cur, self.env.now + self.quantum_ns)

    def _victim_for(self, job: Job) -> Job | None:
        th = job.thread
        # a core without a job here is reserved for a thread going on in this instant
        candidates = [self.running[c] for c in th.allowed if self.running[c] is not None]
        if not candidates:
            return None
        if th.rank > 0:
            low = min(candidates, key=lambda j: (j.thread.rank, -j.seq))
            return low if low.thread.rank < th.rank else None
        cfs = [j for j in candidates if j.thread.rank == 0]
        if not cfs:
            return None
        ahead = max(cfs, key=lambda j: self._vruntime_now(j))
        if self._vruntime_now(ahead) - th.vruntime > self.wakeup_granularity_ns:
            return ahead
        return None

    def _vruntime_now(self, job: Job) -> int:
        return job.thread.vruntime + (self.env.now - job.started_at)

    def _min_vruntime(self) -> int:
        values = [self._vruntime_now(j) for j in self.running if j is not None and j.thread.rank == 0]
        values += [j.thread.vruntime for j in self.waiting if j.thread.rank == 0]
        return min(values) if values else 0

    def _enqueue(self, job: Job, front: bool = False) -> None:
        if front:
            self.waiting.insert(0, job)
        else:
            self.waiting.append(job)

    def _start(self, job: Job, core: int, slice_end: float = math.inf) -> None:
        now = self.env.now
        job.core = core
        job.started_at = now
        job.version += 1
        job.slice_end = math.inf
        self.running[core] = job
        job.thread.last_core = core
        if job.remaining != math.inf:
            self._schedule(job, now + job.remaining)
        if job.thread.rank == 0 and any(self._may_run(w, core) for w in self.waiting):
            self._arm_slice(job, slice_end if now < slice_end < math.inf else now + self.quantum_ns)

    def _arm_slice(self, job: Job, at: float) -> None:
        job.slice_end = at
        if at < job.started_at + job.remaining:
            ev = self.env.timeout(int(at - self.env.now))
            version = job.version
            ev.callbacks.append(lambda _e, j=job, v=version: self._slice_expired(j, v))

    def _schedule(self, job: Job, at: float) -> None:
        ev = self.env.timeout(int(round(at - self.env.now)))
        version = job.version
        ev.callbacks.append(lambda _e, j=job, v=version: self._finished(j, v))

    def _stop(self, job: Job) -> None:
        now = self.env.now
        ran = now - job.started_at
        job.remaining -= ran
        job.thread.cpu_ns += ran
        job.thread.vruntime += ran
        self.busy_ns[job.core] += ran
        if self.record_slices and ran > 0:
            self.slices.append(Slice(job.core, job.thread.name, job.thread.process, job.started_at, now, job.label))
        self.running[job.core] = None
        job.core = -1
        job.version += 1

    def _finished(self, job: Job, version: int) -> None:
        if job.version != version or job.core < 0:
            return
        core = job.core
        slice_end = job.slice_end
        self._stop(job)
        job.remaining = 0
        job.done.succeed()
        if not any(self._may_run(w, core) for w in self.waiting):
            return
        # hold the core for this thread until its process has run (same instant, after ``done``)
        self.reserved[core] = (job.thread, slice_end)
        ev = self.env.timeout(0)
        ev.callbacks.append(lambda _e, c=core, t=job.thread: self._unreserve(c, t))

    def _unreserve(self, core: int, thread: SimThread) -> None:
        res = self.reserved[core]
        if res is not None and res[0] is thread:
            self.reserved[core] = None
            if self.running[core] is None:
                self._dispatch(core)

    def _slice_expired(self, job: Job, version: int) -> None:
        if job.version != version or job.core < 0:
            return
        core = job.core
        nxt = self._pick(core)
        if nxt is None or nxt.thread.rank > 0:
            job.slice_end = math.inf
            if nxt is not None:  # cannot happen: an RT waiter would have preempted already
                self._enqueue(nxt, front=True)
            return
        self._stop(job)
        self._enqueue(job)
        self._start(nxt, core)

    def _may_run(self, job: Job, core: int) -> bool:
        return core in job.thread.allowed

    def _pick(self, core: int) -> Job | None:
        """Remove and return the job that should run next on ``core``."""
        best = None
        for job in self.waiting:
            if core not in job.thread.allowed:
                continue
            if best is None:
                best = job
                continue
            jr, br = job.thread.rank, best.thread.rank
            if jr > br or (jr == br and jr == 0 and job.thread.vruntime < best.thread.vruntime):
                best = job
        if best is not None:
            self.waiting.remove(best)
        return best

    def _dispatch(self, core: int) -> None:
        nxt = self._pick(core)
        if nxt is not None:
            self._start(nxt, core)


RT_QUEUE = -2  # Job.queue of a waiting SCHED_FIFO job (per_core)


@dataclass
class PerCoreScheduler(CpuScheduler):
    """Per-core runqueues, as Linux's CFS keeps them (``runqueues: per_core``).

    What differs from :class:`CpuScheduler` (kernel/sched/fair.c; the names are Linux's):

    - Wake-up (``select_task_rq_fair`` -> ``select_idle_sibling``): an allowed idle core, the
      previous one first; with none idle the thread queues on its previous core (or the allowed core
      with the shortest queue if it may not run there) and may preempt only that core's thread
      (``check_preempt_wakeup``), whose slice is then armed.
    - A core picks only from its own queue: at slice expiry and when its thread blocks.
    - A core left with an empty queue pulls (``newidle_balance`` -> ``load_balance`` ->
      ``can_migrate_task``) the least recently run waiter of the longest other queue that may run
      there and is not cache hot (``task_hot``: it ran less than ``migration_cost_ns`` ago). A
      running thread is never taken.
    - If only hot waiters are left, the core idles until the periodic balance: ticks every
      ``balance_interval_ns`` (on a fixed grid from time 0, like jiffies) pull cold waiters to idle
      cores (``rebalance_domains``, ``nohz_idle_balance``).
    - A thread moved to another core's queue has its virtual runtime carried over relative to the
      queues' minimums (``migrate_task_rq_fair``) and is no longer cache hot.

    SCHED_FIFO threads keep the global semantics of :class:`CpuScheduler` (Linux pushes and pulls
    real-time tasks so that the highest priorities run wherever they are allowed): they wait in one
    real-time queue that every core looks at first.
    """

    migration_cost_ns: int = 500_000
    balance_interval_ns: int = 4_000_000
    rq: list[list[Job]] = field(init=False)
    rt_waiting: list[Job] = field(init=False, default_factory=list)
    min_vruntime: list[int] = field(init=False)
    _tick_pending: bool = field(init=False, default=False)
    pulls: int = field(init=False, default=0)

    def __post_init__(self):
        super().__post_init__()
        self.rq = [[] for _ in range(self.ncores)]
        self.min_vruntime = [0] * self.ncores

    # -- public ---------------------------------------------------------------------------------

    def cancel(self, job: Job) -> None:
        if job.core >= 0:
            core = job.core
            self._stop(job)
            self._dispatch(core)
        elif job.queue == RT_QUEUE:
            self.rt_waiting.remove(job)
            job.queue = -1
        elif job.queue >= 0:
            self.rq[job.queue].remove(job)
            job.queue = -1

    # -- placement ------------------------------------------------------------------------------

    def _arrive(self, job: Job) -> None:
        th = job.thread
        for c in th.allowed:
            res = self.reserved[c]
            if res is not None and res[0] is th and self.running[c] is None:
                self.reserved[c] = None
                self._place(th, c)
                self._start(job, c, slice_end=res[1])
                return
        idle = [c for c in th.allowed if self.running[c] is None and self.reserved[c] is None]
        if idle:
            core = th.last_core if th.last_core in idle else idle[0]
            self._place(th, core)
            self._start(job, core)
            return
        if th.rank > 0:
            victim = self._victim_for(job)
            if victim is None:
                job.queue = RT_QUEUE
                self.rt_waiting.append(job)
                return
            core = victim.core
            self._stop(victim)
            self._requeue(victim, core, front=True)
            self._start(job, core)
            self._want_balance()
            return
        core = th.last_core if th.last_core in th.allowed else min(th.allowed, key=lambda c: len(self.rq[c]))
        self._place(th, core)
        cur = self.running[core]  # None: reserved for a thread going on in this instant
        if cur is not None and cur.thread.rank == 0 and \
                self._vruntime_now(cur) - th.vruntime > self.wakeup_granularity_ns:
            self._stop(cur)
            self._requeue(cur, core)
            self._start(job, core)
            self._want_balance()
            return
        job.queue = core
        self.rq[core].append(job)
        if cur is not None and cur.thread.rank == 0 and cur.slice_end == math.inf:
            self._arm_slice(cur, self.env.now + self.quantum_ns)

    def _place(self, th: SimThread, core: int) -> None:
        """A CFS thread joins ``core``: carry its virtual runtime over if it comes from another core
        (a migrated thread is cold), and bring a sleeper up to the queue's minimum less the credit."""
        if th.policy != "other":
            return
        if th.last_core >= 0 and th.last_core != core:
            th.vruntime += self._core_min_vruntime(core) - self._core_min_vruntime(th.last_core)
            th.last_ran_ns = -math.inf
        credit = self.quantum_ns if self.sleeper_credit_ns is None else self.sleeper_credit_ns
        floor = self._core_min_vruntime(core) - credit
        if th.vruntime < floor:
            th.vruntime = floor

    def _core_min_vruntime(self, core: int) -> int:
        """The least virtual runtime on ``core`` (running or queued); it never goes back."""
        cur = self.running[core]
        values = [j.thread.vruntime for j in self.rq[core] if j.thread.rank == 0]
        if cur is not None and cur.thread.rank == 0:
            values.append(self._vruntime_now(cur))
        if values:
            m = min(values)
            if m > self.min_vruntime[core]:
                self.min_vruntime[core] = m
        return self.min_vruntime[core]

    def _requeue(self, job: Job, core: int, front: bool = False) -> None:
        """A preempted job waits again: an RT one in the real-time queue, a CFS one on its core."""
        if job.thread.rank > 0:
            job.queue = RT_QUEUE
            if front:
                self.rt_waiting.insert(0, job)
            else:
                self.rt_waiting.append(job)
        else:
            job.queue = core
            self.rq[core].append(job)

    # -- running --------------------------------------------------------------------------------

    def _start(self, job: Job, core: int, slice_end: float = math.inf) -> None:
        now = self.env.now
        job.core = core
        job.queue = -1
        job.started_at = now
        job.version += 1
        job.slice_end = math.inf
        self.running[core] = job
        job.thread.last_core = core
        if job.remaining != math.inf:
            self._schedule(job, now + job.remaining)
        if job.thread.rank == 0 and self.rq[core]:
            self._arm_slice(job, slice_end if now < slice_end < math.inf else now + self.quantum_ns)

    def _stop(self, job: Job) -> None:
        super()._stop(job)
        job.thread.last_ran_ns = self.env.now

    def _finished(self, job: Job, version: int) -> None:
        if job.version != version or job.core < 0:
            return
        core = job.core
        slice_end = job.slice_end
        self._stop(job)
        job.remaining = 0
        job.done.succeed()
        if not self._has_waiter_for(core):
            return
        # hold the core for this thread until its process has run (same instant, after ``done``)
        self.reserved[core] = (job.thread, slice_end)
        ev = self.env.timeout(0)
        ev.callbacks.append(lambda _e, c=core, t=job.thread: self._unreserve(c, t))

    def _has_waiter_for(self, core: int) -> bool:
        if self.rq[core] or any(core in j.thread.allowed for j in self.rt_waiting):
            return True
        return any(core in j.thread.allowed for c, q in enumerate(self.rq) if c != core for j in q)

    def _slice_expired(self, job: Job, version: int) -> None:
        if job.version != version or job.core < 0:
            return
        core = job.core
        nxt = self._pick_own(core)
        if nxt is None:
            job.slice_end = math.inf
            return
        self._stop(job)
        self._requeue(job, core)
        self._start(nxt, core)
        self._want_balance()

    def _pick_rt(self, core: int) -> Job | None:
        best = None
        for job in self.rt_waiting:
            if core in job.thread.allowed and (best is None or job.thread.rank > best.thread.rank):
                best = job
        if best is not None:
            self.rt_waiting.remove(best)
        return best

    def _pick_own(self, core: int) -> Job | None:
        queue = self.rq[core]
        if not queue:
            return None
        best = queue[0]
        for job in queue:
            if job.thread.vruntime < best.thread.vruntime:
                best = job
        queue.remove(best)
        return best

    def _pick(self, core: int) -> Job | None:
        if self.rt_waiting:
            rt = self._pick_rt(core)
            if rt is not None:
                return rt
        return self._pick_own(core)

    def _pull(self, core: int) -> Job | None:
        """Remove and return a cold waiter of another core's queue that may run on ``core``: from
        the longest queue first, the least recently run first."""
        now = self.env.now
        others = sorted((c for c in range(self.ncores) if c != core and self.rq[c]), key=lambda c: -len(self.rq[c]))
        for src in others:
            best = None
            for job in self.rq[src]:
                th = job.thread
                if core in th.allowed and now - th.last_ran_ns >= self.migration_cost_ns and (
                        best is None or th.last_ran_ns < best.thread.last_ran_ns):
                    best = job
            if best is not None:
                self.rq[src].remove(best)
                th = best.thread
                th.vruntime += self._core_min_vruntime(core) - self._core_min_vruntime(src)
                self.pulls += 1
                return best
        return None

    def _dispatch(self, core: int) -> None:
        nxt = self._pick(core)
        if nxt is None:
            nxt = self._pull(core)
        if nxt is not None:
            self._start(nxt, core)
        else:
            self._want_balance()

    # -- periodic load balancing ----------------------------------------------------------------

    def _want_balance(self) -> None:
        """Arm the next balance tick if an idle core could take a waiter from another core."""
        if self._tick_pending or None not in self.running:
            return
        for c in range(self.ncores):
            if self.running[c] is None and self.reserved[c] is None and any(
                    c in j.thread.allowed for s, q in enumerate(self.rq) if s != c for j in q):
                self._tick_pending = True
                now = self.env.now
                at = (now // self.balance_interval_ns + 1) * self.balance_interval_ns
                ev = self.env.timeout(at - now)
                ev.callbacks.append(self._balance_tick)
                return

    def _balance_tick(self, _event) -> None:
        self._tick_pending = False
        for c in range(self.ncores):
            if self.running[c] is None and self.reserved[c] is None:
                job = self._pull(c)
                if job is not None:
                    self._start(job, c)
        self._want_balance()


def make_cpu_scheduler(env: simpy.Environment, ncores: int, scheduler, record_slices: bool = False) -> CpuScheduler:
    """The CPU scheduler a platform's ``scheduler`` section describes (rtsim.platform.Scheduler)."""
    ms = 1_000_000
    common = dict(quantum_ns=int(round(scheduler.quantum_ms * ms)),
                  wakeup_granularity_ns=int(round(scheduler.wakeup_granularity_ms * ms)),
                  record_slices=record_slices,
                  sleeper_credit_ns=None if scheduler.sleeper_credit_ms is None
                  else int(round(scheduler.sleeper_credit_ms * ms)))
    if scheduler.runqueues == "per_core":
        return PerCoreScheduler(env, ncores, migration_cost_ns=int(round(scheduler.migration_cost_ms * ms)),
                                balance_interval_ns=int(round(scheduler.balance_interval_ms * ms)), **common)
    return CpuScheduler(env, ncores, **common)
