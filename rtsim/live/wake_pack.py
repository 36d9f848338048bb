"""Does this host's kernel pack a woken thread onto its waker's busy CPU while another CPU idles?

A writer process on ``cores[0]`` loops: sleep ``gap`` ms, spin 1 ms, write one byte to a pipe, spin
1 ms. A reader process waits on the pipe; before each wait it is moved to ``cores[0]`` and given both
cores back, so its previous CPU is the writer's, busy, while ``cores[1]`` idles. Each wake-up records
the CPU the reader runs on. Linux as released sends it to the idle CPU (``select_idle_sibling``); a
guest kernel that packs virtual CPUs (``/proc/sys/kernel/sched_vcpu_pack``) keeps it on the writer's
CPU while that CPU's utilisation is below a bound, which the gaps sweep. The utilisation is the
kernel's own (``cfs_rq`` ``util_avg`` / 1024 of the writer's CPU, sampled from
/sys/kernel/debug/sched/debug when readable) and the writer's CPU time over wall time.
"""

from __future__ import annotations

import ctypes
import os
import re
import threading
import time
from pathlib import Path

GAPS_MS = (0.0, 0.6, 0.8, 0.9, 1.0, 2.0, 4.0)
SPIN_MS = 1.0  # before and after each write
SCHED_DEBUG = Path("/sys/kernel/debug/sched/debug")
PACK_SYSCTL = Path("/proc/sys/kernel/sched_vcpu_pack")
_CFS_UTIL = re.compile(r"cfs_rq\[(\d+)\]:/\n(?:  \..*\n)*?  \.util_avg\s+: (\d+)\n")


def warmup(n: int) -> int:
    """Wake-ups not counted while the utilisation averages settle (a third)."""
    return n // 3


def _spin(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def _reader(rfd: int, ready_w: int, n: int, out_w: int, cores: tuple[int, int]) -> None:
    getcpu = ctypes.CDLL(None).sched_getcpu
    on_writer = 0
    for i in range(n):
        os.sched_setaffinity(0, {cores[0]})
        os.sched_setaffinity(0, set(cores))
        os.write(ready_w, b"r")
        os.read(rfd, 1)
        on_writer += getcpu() == cores[0] and i >= warmup(n)
    os.write(out_w, on_writer.to_bytes(4, "little"))


def _kernel_util_sampler(cpu: int, samples: list, stop: threading.Event) -> None:
    while not stop.wait(0.05):
        try:
            found = dict(_CFS_UTIL.findall(SCHED_DEBUG.read_text()))
        except OSError:
            return
        if str(cpu) in found:
            samples.append(int(found[str(cpu)]) / 1024)


def live_point(gap_ms: float, n: int, cores: tuple[int, int] = (0, 1)) -> dict:
    """``n`` wake-ups at one gap: the share on the writer's CPU and the writer's utilisation."""
    rfd, wfd = os.pipe()
    ready_r, ready_w = os.pipe()
    out_r, out_w = os.pipe()
    pid = os.fork()
    if pid == 0:
        try:
            _reader(rfd, ready_w, n, out_w, cores)
        finally:
            os._exit(0)
    old = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cores[0]})
    samples: list[float] = []
    stop = threading.Event()
    sampler = threading.Thread(target=_kernel_util_sampler, args=(cores[0], samples, stop), daemon=True)
    sampler.start()
    try:
        wall0, cpu0 = time.monotonic(), time.thread_time()
        for _ in range(n):
            os.read(ready_r, 1)
            if gap_ms:
                time.sleep(gap_ms / 1000)
            _spin(SPIN_MS / 1000)
            os.write(wfd, b"w")
            _spin(SPIN_MS / 1000)
        wall, cpu = time.monotonic() - wall0, time.thread_time() - cpu0
        on_writer = int.from_bytes(os.read(out_r, 4), "little")
        os.waitpid(pid, 0)
    finally:
        stop.set()
        os.sched_setaffinity(0, old)
        for fd in (rfd, wfd, ready_r, ready_w, out_r, out_w):
            os.close(fd)
    kernel = samples[len(samples) // 3:]
    return {"gap_ms": gap_ms, "wakeups": n, "on_writer_core": round(on_writer / (n - warmup(n)), 3),
            "writer_util": round(cpu / wall, 3),
            "kernel_util": round(sum(kernel) / len(kernel), 3) if kernel else None}


def estimate_bound(points: list[dict]) -> float | None:
    """The utilisation below which wake-ups stay on the waker's CPU, None if they do not (the
    wake-ups at the lowest utilisation mostly leave it). Utilisation: the kernel's where sampled,
    else the writer's CPU share. Going up from the lowest, the bound is midway between the last
    point that kept most wake-ups and the first that did not (at most 1)."""
    key = "kernel_util" if all(p.get("kernel_util") is not None for p in points) else "writer_util"
    kept = None
    for p in sorted(points, key=lambda p: p[key]):
        if p["on_writer_core"] < 0.5:
            return None if kept is None else round(min(1.0, (kept + p[key]) / 2), 2)
        kept = p[key]
    return None if kept is None else round(min(1.0, kept), 2)


def measure_wake_pack(cores: list[int], n: int = 300, gaps=GAPS_MS, progress=None) -> dict:
    """The sweep on the first two of ``cores``: its points, the estimated bound (None: no packing)
    and the packing sysctl if the kernel has one."""
    pair = (cores[0], cores[1])
    points = []
    for i, gap in enumerate(gaps):
        if progress:
            progress(f"gap {gap} ms ({i + 1}/{len(gaps)})")
        points.append(live_point(gap, n, pair))
    return {"cores": list(pair), "spin_ms": SPIN_MS, "points": points, "bound": estimate_bound(points),
            "sysctl": PACK_SYSCTL.read_text().strip() if PACK_SYSCTL.exists() else None}
