"""What the benchmarks with a live part share: how they name the platform file, and the host set-up."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def platform_label(path: Path) -> str:
    """The platform file's path as the results name it: relative to the repository when inside it."""
    return str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)


def prepare_cpus_0_and_1() -> None:
    """Refuse a host without CPUs 0 and 1 to run on; raise this process to nice -20 where permitted
    (the live runs' niceness, so that other users' programs barely reach the measurement)."""
    if os.cpu_count() < 2 or not {0, 1} <= os.sched_getaffinity(0):
        raise SystemExit("the live part needs CPUs 0 and 1")
    try:
        os.nice(-20)
    except PermissionError:
        pass
