"""Where a thread woken by a writer goes while another core idles: this host's kernel against the model.

Live (``rtsim.live.wake_pack``, which ``rtsim calibrate`` runs too): a writer process on CPU 0 loops:
sleep ``gap`` ms, spin 1 ms, write to a pipe, spin 1 ms. A reader process waits on the pipe; before
each wait it is moved to CPU 0 and given both CPUs back (affinity {0} then {0, 1}), so its previous
CPU is the writer's, busy, while CPU 1 idles. Each wake-up records the CPU the reader runs on. A
plain Linux kernel sends it to the idle CPU 1 (``select_idle_sibling``); a kernel that packs virtual
CPUs (``/proc/sys/kernel/sched_vcpu_pack``) keeps it on the writer's CPU while that CPU's
utilisation is low. The writer's utilisation is its CPU time over wall time; with
/sys/kernel/debug/sched/debug readable (root, debugfs), also the kernel's own figure, CPU 0's
``cfs_rq`` ``util_avg`` / 1024, sampled every 50 ms. The first third of the wake-ups, while the
averages settle, is not counted. The bound estimated from the sweep is what ``rtsim calibrate``
would set as ``scheduler.wake_pack``.

Model: the same loop in rtsim's per-core scheduler with the platform's scheduler section (default
profiles/platforms/x86-dev-live.yaml): the share of wake-ups on the writer's core at each gap.

    python benchmarks/wake_pack.py [--platform FILE] [--wakeups N] [--gaps 0,0.8,...] [--json OUT]

Linux needs two CPUs (0 and 1) for the live part. Absolute figures hold for this host only.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.live_host import platform_label, prepare_cpus_0_and_1  # noqa: E402
from rtsim.atomic_io import write_json_atomic  # noqa: E402
from rtsim.live.wake_pack import GAPS_MS, PACK_SYSCTL, SPIN_MS, estimate_bound, live_point, warmup  # noqa: E402

MS = 1_000_000
READ_US = 20  # the reader's work after each wake-up (model)


def model_point(scheduler, gap_ms: float, n: int) -> dict:
    """The same loop in the model: the share of wake-ups that run on the writer's core."""
    import simpy

    from rtsim.engine.cpu import SimThread, make_cpu_scheduler

    env = simpy.Environment()
    cpu = make_cpu_scheduler(env, 2, scheduler)
    writer = SimThread("writer", "writer", (0,))
    reader = SimThread("reader", "reader", (0, 1), last_core=0)
    wakes: list[simpy.Event] = []
    cores: list[int] = []

    def write_loop():
        for _ in range(n):
            if gap_ms:
                yield env.timeout(int(gap_ms * MS))
            yield cpu.execute(writer, int(SPIN_MS * MS))
            reader.waker = writer
            wakes.pop(0).succeed()
            yield cpu.execute(writer, int(SPIN_MS * MS))

    def read_loop():
        for _ in range(n):
            reader.last_core = 0  # moved to the writer's core before each wait, as live
            ev = env.event()
            wakes.append(ev)
            yield ev
            done = cpu.execute(reader, READ_US * 1000)
            cores.append(next((j.core for j in cpu.running if j is not None and j.thread is reader), -1))
            yield done
            cores[-1] = reader.last_core if cores[-1] < 0 else cores[-1]

    env.process(read_loop())
    env.process(write_loop())
    env.run()
    counted = cores[warmup(n):]
    return {"gap_ms": gap_ms, "on_writer_core": round(sum(c == 0 for c in counted) / len(counted), 3),
            "writer_util": round(2 * SPIN_MS / (2 * SPIN_MS + gap_ms), 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--platform", type=Path, default=ROOT / "profiles" / "platforms" / "x86-dev-live.yaml")
    ap.add_argument("--wakeups", type=int, default=300, help="per gap (default 300)")
    ap.add_argument("--gaps", default=",".join(str(g) for g in GAPS_MS), help="writer sleeps, ms")
    ap.add_argument("--no-live", action="store_true", help="the model only")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    from rtsim.platform import load_platform

    gaps = [float(g) for g in args.gaps.split(",")]
    plat = load_platform(args.platform)
    out = {"platform": platform_label(args.platform),
           "wake_pack": plat.scheduler.wake_pack, "spin_ms": SPIN_MS,
           "model": [model_point(plat.scheduler, g, args.wakeups) for g in gaps]}
    if not args.no_live:
        prepare_cpus_0_and_1()
        live = []
        for i, g in enumerate(gaps):
            print(f"live gap {g} ms ({i + 1}/{len(gaps)})", file=sys.stderr, flush=True)
            live.append(live_point(g, args.wakeups))
        out["live"] = live
        out["live_bound"] = estimate_bound(live)
        out["host"] = {"kernel": os.uname().release,
                       "sched_vcpu_pack": PACK_SYSCTL.read_text().strip() if PACK_SYSCTL.exists() else None}
    print(f"Wake-ups of a reader whose previous CPU (0) is busy with its writer while CPU 1 idles, "
          f"{args.wakeups} per gap; model from {out['platform']} (wake_pack {out['wake_pack']}).")
    print("| writer gap ms | live: writer util | live: kernel util CPU 0 | live: on writer's CPU | "
          "model: writer util | model: on writer's core |")
    print("|---|---|---|---|---|---|")
    for i, m in enumerate(out["model"]):
        lv = out["live"][i] if "live" in out else {}
        ku = lv.get("kernel_util")
        print(f"| {m['gap_ms']:g} | {lv.get('writer_util', '-')} | {'-' if ku is None else ku} | "
              f"{lv.get('on_writer_core', '-')} | {m['writer_util']} | {m['on_writer_core']} |")
    if "live" in out:
        print(f"Estimated bound (rtsim calibrate's scheduler.wake_pack): {out['live_bound']}")
    if args.json:
        write_json_atomic(args.json, out, indent=1)
        print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
