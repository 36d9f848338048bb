"""glibc malloc's thresholds, set so that a detector's per-frame buffers stay in the process.

A stage's execution time includes what the C allocator does. glibc serves a request of at least
``M_MMAP_THRESHOLD`` (128 KiB at start, raised up to 32 MiB as mapped chunks are freed) with a fresh
``mmap`` and unmaps it on ``free``, and returns the top of the heap to the kernel once more than
``M_TRIM_THRESHOLD`` of it is free (twice the mmap threshold while that adjusts itself). A network
whose activations are tens of megabytes a frame then takes fresh zero pages from the kernel every
frame: measured here (docs/profiling.md, "Page faults"), the beta-VAE original's encoder made 12,512
minor page faults per frame, 35-55 ms of kernel time in a 120-170 ms stage, and how many depends on
the process's allocation history and on the thread (its arena), so the same stage cost differently in
the profiler and in a live rclpy process.

``steady`` fixes both thresholds (mmap 1 GiB, trim 4 GiB) from the process's start
(``MALLOC_MMAP_THRESHOLD_`` / ``MALLOC_TRIM_THRESHOLD_``, which glibc reads when it initialises):
after the first frames the buffers are reused and the stage makes no page faults (0 per frame, the
encoder 82 ms against 86-199 ms with 0-25,058 faults per frame in five default runs on the same loaded
host). Set later with ``mallopt`` the same values did not stop the faults in the profiler, so a command
asked for ``steady`` starts itself again with the variables set (:func:`ensure`); the processes it
forks or starts inherit them. A deployment that sets the same variables gets the same behaviour; one
that does not is closer to ``default``, whose cost varies with the process's history.
"""

from __future__ import annotations

import os
import sys

from rtsim.errors import InputError

#: name -> (mmap threshold, trim threshold) in bytes; None: glibc's own dynamic thresholds
SETTINGS: dict[str, tuple[int, int] | None] = {
    "default": None,
    "steady": (2**30, 4 * 2**30),
}
_MARK = "RTSIM_MALLOC"


def check(name: str, field: str = "malloc") -> str:
    if name not in SETTINGS:
        raise InputError(f"unknown malloc setting {name!r} (one of {', '.join(SETTINGS)})", field=field)
    return name


def environment(name: str) -> dict[str, str]:
    """Variables that give a process started with them the setting ``name`` from its first allocation."""
    values = SETTINGS[check(name)]
    if values is None:
        return {}
    return {"MALLOC_MMAP_THRESHOLD_": str(values[0]), "MALLOC_TRIM_THRESHOLD_": str(values[1])}


def current() -> str:
    """The setting this process started with."""
    for name in SETTINGS:
        env = environment(name)
        if env and all(os.environ.get(k) == v for k, v in env.items()):
            return name
    return "default"


def ensure(name: str) -> dict:
    """Make this process run with ``name``: for ``steady``, start this command again with the variables
    set unless it already has them (``os.execve``: same arguments, same process id)."""
    check(name)
    if name == "default" or current() == name:
        return {"malloc": current(), **({k: int(v) for k, v in environment(current()).items()})}
    if os.environ.get(_MARK) == name:  # started again and still not in effect: do not loop
        raise InputError(f"could not start with malloc: {name}", field="malloc")
    env = {**os.environ, **environment(name), _MARK: name}
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, "-m", "rtsim", *sys.argv[1:]], env)
    raise AssertionError("unreachable")
