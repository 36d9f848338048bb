"""Per-core runqueues, as Linux's fair class keeps them (``platform.scheduler.runqueues: per_core``).

kernel/sched/fair.c, function names of 5.x kernels (``sched_balance_*`` since 6.10):

- Wake-up (``try_to_wake_up`` -> ``select_task_rq_fair`` -> ``select_idle_sibling``): the core is
  chosen when the thread is woken, in the waker's context (:meth:`PerCoreQueues.wake`), with the
  waker's core counted busy while the waker runs there; an allowed idle core (as the placement rule,
  :mod:`.placement`, finds one), else the thread queues on its previous core (or the allowed core with
  the shortest queue if it may not run there) and may preempt only that core's thread
  (``check_preempt_wakeup``; the preemption rule, :mod:`.fair` or :mod:`.eevdf`). A thread that
  arrives without a wake-up (going on with more work, handed a lock) is placed as it arrives.
- A core picks only from its own queue: at slice expiry and when its thread blocks.
- A core left with an empty queue pulls a cold waiter from another queue, and periodic balances pull
  the ones that have cooled down (:mod:`.balance`).

SCHED_FIFO threads keep the global semantics (Linux pushes and pulls real-time tasks so that the
highest priorities run wherever they are allowed): they wait in one real-time queue that every core
looks at first.
"""

from __future__ import annotations

from rtsim.engine.sched.balance import Balancer, make_newidle
from rtsim.engine.sched.core import INF, Job, SchedulerCore, SimThread
from rtsim.engine.sched.eevdf import EevdfPolicy
from rtsim.engine.sched.fair import CfsPolicy
from rtsim.engine.sched.placement import make_placement

RT_QUEUE = -2  # Job.queue of a waiting SCHED_FIFO job


class PerCoreQueues(SchedulerCore):
    """The core with one queue per core and the named rules: wake-up placement (``idle_scan``),
    preemption (``eevdf`` or CFS with ``slices_at_ticks``), balancing (``newidle``,
    ``cache_nice_tries``, ``migration_cost_ns``, ``balance_interval_ns``)."""

    places_on_wake = True

    def __init__(self, env, ncores: int, *, migration_cost_ns: int = 500_000, balance_interval_ns: int = 4_000_000,
                 eevdf: bool = False, base_slice_ns: int = 1_400_000, tick_ns: int = 4_000_000,
                 slices_at_ticks: bool = False, cache_nice_tries: int | None = None, idle_scan: str = "always",
                 newidle: str = "always", seed: int = 0, **kw):
        super().__init__(env, ncores, **kw)
        self.rq: list[list[Job]] = [[] for _ in range(ncores)]
        self.rt_waiting: list[Job] = []
        self.min_vruntime = [0] * ncores
        #: rd->overloaded: some core has had a waiter since the last balance looked
        self.overloaded = False
        self.base_slice_ns, self.tick_ns = base_slice_ns, tick_ns
        self.eevdf = eevdf
        self.policy = EevdfPolicy(self) if eevdf else CfsPolicy(self, slices_at_ticks)
        self.placement = make_placement(idle_scan, self)
        self.balancer = Balancer(self, migration_cost_ns, balance_interval_ns, cache_nice_tries, slices_at_ticks,
                                 make_newidle(newidle, self, seed))
        #: the core chosen for each woken thread, taken when it arrives after its wake-up latency
        self.wake_core: dict[SimThread, int] = {}

    @property
    def pulls(self) -> int:
        return self.balancer.pulls

    # -- placement ------------------------------------------------------------------------------

    def wake(self, thread: SimThread, waker: SimThread | None = None) -> None:
        """Choose now the core ``thread`` (a CFS thread) will run on when it arrives, with the waker's
        core counted busy when the waker runs there at this instant."""
        if thread.rank > 0:
            return
        running, reserved = self.running, self.reserved
        busy = -1
        if waker is not None and any(j is not None and j.thread is waker for j in running):
            busy = waker.last_core
        idle = [c for c in thread.allowed if running[c] is None and reserved[c] is None and c != busy]
        core = self.placement.idle_core(thread, idle) if idle else None
        self.wake_core[thread] = core if core is not None else self.home_core(thread)

    def placed_on_arrival(self, thread: SimThread) -> None:
        self.wake_core.pop(thread, None)

    def home_core(self, th: SimThread) -> int:
        """Where a waking thread with no idle core queues: its previous core, else the allowed core
        with the shortest queue."""
        return th.last_core if th.last_core in th.allowed else min(th.allowed, key=lambda c: len(self.rq[c]))

    def _arrive(self, job: Job) -> None:
        th = job.thread
        chosen = self.wake_core.pop(th, None) if self.wake_core else None
        kept = self._take_reserved(th) if self.n_reserved else None
        if kept is not None:
            self.policy.place_continuing(th, kept[0])
            self._start(job, kept[0], slice_end=kept[1])
            return
        running, reserved = self.running, self.reserved
        idle = [c for c in th.allowed if running[c] is None and reserved[c] is None]
        target = None  # a busy core it was placed on when woken
        if chosen is not None:
            core = chosen if chosen in idle else None
            target = None if core is not None else chosen
        else:
            core = self.placement.idle_core(th, idle) if idle else None
        if core is not None:
            self.policy.place(th, core)
            self._start(job, core)
            return
        if th.rank > 0:
            victim = self._rt_victim(th)
            if victim is None:
                job.queue = RT_QUEUE
                self.rt_waiting.append(job)
                return
            core = victim.core
            self._stop(victim)
            self.requeue(victim, core, front=True)
            self._start(job, core)
            self.balancer.want_balance()
            return
        if self.policy.arrive_queued(job, target):
            if target is not None:
                self.balancer.want_balance()
            return
        core = target if target is not None else self.home_core(th)
        self.policy.place(th, core)
        cur = running[core]  # None: reserved for a thread going on in this instant
        if cur is not None and cur.thread.rank == 0 and \
                self._wakeup_preempts(self._vruntime_now(cur) - th.vruntime):
            self._stop(cur)
            self.requeue(cur, core)
            self._start(job, core)
            self.balancer.want_balance()
            return
        job.queue = core
        self.rq[core].append(job)
        self.overloaded = True
        if cur is not None and cur.thread.rank == 0 and cur.slice_end == INF:
            self._arm_slice(cur, self.policy.slice_end(cur))
        if target is not None:
            self.balancer.want_balance()

    def core_min_vruntime(self, core: int) -> int:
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

    def requeue(self, job: Job, core: int, front: bool = False) -> None:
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
            self.overloaded = True

    # -- running --------------------------------------------------------------------------------

    def _start(self, job: Job, core: int, slice_end: float = INF) -> None:
        job.queue = -1
        if self.placement.tracks_util and self.running[core] is None:
            self.placement.util_now(core)  # the idle time up to now
        self._begin(job, core)
        self.policy.started(job, core, slice_end)

    def _stop(self, job: Job) -> None:
        if job.core >= 0:
            if self.placement.tracks_util:
                self.placement.util_now(job.core)  # the running time up to now
            self.policy.stopping(job)
        super()._stop(job)

    def _finishing(self, job: Job, core: int):
        return self.policy.finishing(job, core)

    def _left_idle(self, core: int) -> None:
        self.balancer.left_idle(core)

    def _has_waiter_for(self, core: int) -> bool:
        if self.rq[core] or any(core in j.thread.allowed for j in self.rt_waiting):
            return True
        return any(core in j.thread.allowed for c, q in enumerate(self.rq) if c != core for j in q)

    def _slice_expired(self, job: Job, version: int) -> None:
        if job.version != version or job.core < 0:
            return
        self.policy.slice_expired(job, job.core)

    def _remove_waiting(self, job: Job) -> None:
        if job.queue == RT_QUEUE:
            self.rt_waiting.remove(job)
            job.queue = -1
        elif job.queue >= 0:
            self.rq[job.queue].remove(job)
            job.queue = -1

    def _pick_rt(self, core: int) -> Job | None:
        best = None
        for job in self.rt_waiting:
            if core in job.thread.allowed and (best is None or job.thread.rank > best.thread.rank):
                best = job
        if best is not None:
            self.rt_waiting.remove(best)
        return best

    def pick_own(self, core: int) -> Job | None:
        queue = self.rq[core]
        if not queue:
            return None
        best = self.policy.pick(core, queue)
        queue.remove(best)
        return best

    def _pick(self, core: int) -> Job | None:
        if self.rt_waiting:
            rt = self._pick_rt(core)
            if rt is not None:
                return rt
        return self.pick_own(core)

    def _dispatch(self, core: int) -> None:
        nxt = self._pick(core)
        if nxt is None:
            nxt = self.balancer.newidle_pull(core)
        if nxt is not None:
            self._start(nxt, core)
        else:
            self.balancer.want_balance()
