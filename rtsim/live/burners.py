"""CPU burners: spend a given amount of the calling thread's CPU time, with or without the GIL.

- :func:`burn_gil`: a pure-Python loop that holds the interpreter lock (an rclpy callback's Python
  code). It stops when the thread's CPU time (``time.thread_time_ns``) has advanced by the target, so
  preemption by the OS or waiting for the GIL does not shorten the work. It reads that clock rarely
  (runs of iterations sized from a measured rate, as the native burner does): each read enters the
  kernel, which then accounts the thread's run time and may hand the core to a thread waiting on it
  (``update_curr``), as the Python code of a real callback, which makes no system call, would not.
- :func:`burn_nogil`: native code that releases the interpreter lock for the whole burn (PyTorch or
  OpenCV kernels): ``hashlib.pbkdf2_hmac`` runs OpenSSL's PBKDF2 with the GIL released, a pure
  compute loop with no memory traffic whose CPU time is proportional to its iteration count. The count
  comes from a rate measured once per process (:func:`calibrate_nogil`); a short top-up corrects an
  undershoot, so the thread's CPU time advances by the target within a few percent.

Both kinds are checked by ``tests/live/test_burners.py`` (a spinner thread measures whether the GIL
was released, and two burners pinned to one core take twice the wall time).
"""

from __future__ import annotations

import hashlib
import time

_PW, _SALT = b"rtsim-live", b"burner-salt-0000"
_state = {"ns_per_iter": None}

#: a top-up smaller than this is skipped (each native call re-acquires the GIL once at its end)
TOPUP_MIN_NS = 25_000
#: the most one native call aims at: a rate estimate that is off (a slower core than when it was
#: measured) then costs at most its error on this much, not on the whole burn
CHUNK_NS = 4_000_000


#: a GIL burn stops once less than this is left (one run of the loop costs a few microseconds)
GIL_TOPUP_MIN_NS = 10_000
#: the most one run of the Python loop aims at between two reads of the CPU clock
GIL_CHUNK_NS = 1_000_000
_gil_state = {"ns_per_iter": None}


def _python_loop(n: int) -> int:
    x = 0
    for _ in range(n):
        for i in range(200):
            x += i
    return x


def _gil_ns_per_iteration() -> float:
    """CPU ns one run of the loop takes on this thread, measured once per process (best of three)."""
    if _gil_state["ns_per_iter"] is None:
        best = None
        for _ in range(3):
            t0 = time.thread_time_ns()
            _python_loop(200)
            rate = (time.thread_time_ns() - t0) / 200
            best = rate if best is None else min(best, rate)
        _gil_state["ns_per_iter"] = best
    return _gil_state["ns_per_iter"]


def burn_gil(ns: int) -> int:
    """Hold the GIL and the CPU for ``ns`` of this thread's CPU time. Returns the CPU ns spent.

    Runs of at most :data:`GIL_CHUNK_NS` between reads of the CPU clock: each aims at 90% of what
    it covers with the current rate estimate (75% once less than a run is left) until less than
    :data:`GIL_TOPUP_MIN_NS` is left, which one last run covers by the estimate; runs of 200 us or
    more update the estimate. A 0.5 ms burn reads the clock about five times, most of them in its
    last tenth; a 60 ms one about seventy.
    """
    rate = _gil_ns_per_iteration()
    clock = time.thread_time_ns
    start = c0 = clock()
    target = int(ns)
    left = target
    aim = 0.9
    while left > GIL_TOPUP_MIN_NS:
        iters = max(1, int(aim * min(left, GIL_CHUNK_NS) / rate))
        _python_loop(iters)
        c1 = clock()
        if c1 - c0 >= 200_000:
            rate = 0.5 * rate + 0.5 * (c1 - c0) / iters
        left = target - (c1 - start)
        aim = 0.9 if left > GIL_CHUNK_NS else 0.75
        c0 = c1
    _gil_state["ns_per_iter"] = rate
    if left > rate / 2:  # the rest, by the estimate
        _python_loop(round(left / rate))
    return clock() - start


def calibrate_nogil(target_ns: int = 20_000_000) -> float:
    """Measure the CPU ns one PBKDF2 iteration takes on this thread (best of three)."""
    best = None
    iters = 20_000
    for _ in range(3):
        t0 = time.thread_time_ns()
        hashlib.pbkdf2_hmac("sha256", _PW, _SALT, iters)
        dt = time.thread_time_ns() - t0
        rate = dt / iters
        best = rate if best is None else min(best, rate)
        iters = max(1000, int(target_ns / 3 / max(rate, 1e-3)))
    _state["ns_per_iter"] = best
    return best


def ns_per_iteration() -> float:
    if _state["ns_per_iter"] is None:
        calibrate_nogil()
    return _state["ns_per_iter"]


def burn_nogil(ns: int) -> int:
    """Spend ``ns`` of this thread's CPU time in native code with the GIL released.

    Native calls of at most :data:`CHUNK_NS` each: the first aims at 95% of what it covers with the
    current rate estimate, the later ones at 80% of what is left (so an error of the estimate does
    not overshoot); every call of 200 us or more updates the estimate (an iteration costs more CPU
    time on a core whose caches another thread just used, so a rate measured on an idle core
    undershoots). About one native call per 4 ms, plus a top-up, hence as many re-acquisitions of
    the GIL.
    """
    rate = ns_per_iteration()
    clock = time.thread_time_ns
    start = clock()
    target = int(ns)
    left = target
    aim = 0.95
    while left > TOPUP_MIN_NS:
        iters = max(1, int(aim * min(left, CHUNK_NS) / rate))
        c0 = clock()
        hashlib.pbkdf2_hmac("sha256", _PW, _SALT, iters)
        c1 = clock()
        if c1 - c0 >= 200_000:
            rate = 0.5 * rate + 0.5 * (c1 - c0) / iters
        left = target - (c1 - start)
        aim = 0.95 if left > CHUNK_NS else 0.8
    _state["ns_per_iter"] = rate
    return clock() - start


def burn(ns: int, gil: bool) -> int:
    return burn_gil(ns) if gil else burn_nogil(ns)
