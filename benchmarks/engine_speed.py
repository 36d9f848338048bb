"""Engine speed: one simulated hour of a 20 fps three-callback pipeline, MultiThreadedExecutor x 4.

Prints how it was measured: the host, Python and SimPy versions, the scenario, and for each of
--repeat runs the wall time, callback executions per wall second and the simulated-to-wall ratio.
Target (issue 2): >= 20,000 callback executions per second on one core (ratio >= 300).

    python benchmarks/engine_speed.py [--hours 1] [--repeat 3] [--runqueues global,per_core,per_core+eevdf]

With several --runqueues models the runs alternate between them and the last line gives each
model's median wall time relative to the first's (the very first run of a process is slower, so
compare with --repeat 3 or more). --contended times instead the live study's most
contended case: optical-flow Chain-MT, three processes on 2 cores at 148 Hz (1.3x its onset).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import simpy

from rtsim.engine import simulate
from rtsim.scenario import scenario_from_dict


def sched(model: str) -> dict:
    """A model name as --runqueues takes it: 'global', 'per_core', or 'per_core+eevdf' (wakeup: eevdf)."""
    runqueues, _, wakeup = model.partition("+")
    return {"runqueues": runqueues, **({"wakeup": wakeup} if wakeup else {})}


def pipeline(hours: float, runqueues: str = "global") -> dict:
    def seg(mean):
        return [{"resource": "cpu", "ms": {"dist": "lognormal", "mean": mean, "std": mean / 5}}]

    return {
        "name": "bench-3cb-mt4",
        "platform": {"cores": 4, "scheduler": sched(runqueues)},
        "run": {"duration_s": hours * 3600, "warmup_s": 1, "seed": 7},
        "sources": [{"name": "camera", "topic": "/image", "rate_hz": 20, "jitter_ms": 1, "bytes": 921600}],
        "processes": [{"name": "detector", "executor": {"kind": "multi_threaded", "threads": 4}, "nodes": [
            {"name": "pre", "callbacks": [{"name": "on_image", "subscribe": "/image", "work": seg(12),
                                           "publish": [{"topic": "/features", "bytes": 4096}]}]},
            {"name": "enc", "callbacks": [{"name": "on_features", "subscribe": "/features", "work": seg(15),
                                           "publish": [{"topic": "/latent", "bytes": 288}]}]},
            {"name": "score", "callbacks": [{"name": "on_latent", "subscribe": "/latent", "work": seg(3),
                                             "publish": [{"topic": "/score", "bytes": 8}]}]},
        ]}],
        "chains": [{"name": "e2e", "from": "/image", "to": "score/on_latent"}],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--runqueues", default="global", help="scheduler models to time, comma separated")
    ap.add_argument("--contended", action="store_true", help="the live study's OF Chain-MT, 2 cores, 148 Hz")
    args = ap.parse_args()
    models = args.runqueues.split(",")
    if args.contended:
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
        from benchmarks.live_validation import scenario

        scenarios = {m: scenario("of", "chain-mt", 2, 148.2, scheduler=sched(m)) for m in models}
    else:
        scenarios = {m: scenario_from_dict(pipeline(args.hours, m)) for m in models}
    sc = scenarios[models[0]]
    print(f"host: {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"python {platform.python_version()}, simpy {simpy.__version__}; one process, one core used")
    what = "148 Hz, 3 processes, 2 cores" if args.contended else "20 fps, 3 callbacks, multi_threaded x 4, 4 cores"
    print(f"scenario: {sc.name}, {args.hours:g} h simulated, {what}")
    walls = {m: [] for m in models}
    counts = {}
    for i in range(args.repeat):
        for m in models:
            t0 = time.perf_counter()
            res = simulate(scenarios[m], duration_s=args.hours * 3600)
            wall = time.perf_counter() - t0
            walls[m].append(wall)
            n = counts[m] = len(res.callbacks)
            print(f"run {i + 1} ({m}): {n} callback executions in {wall:.2f} s wall: {n / wall:,.0f} /s, "
                  f"simulated/wall = {args.hours * 3600 / wall:,.0f}")
    for m in models:
        wall = statistics.median(walls[m])
        print(f"median ({m}): {counts[m] / wall:,.0f} callback executions per wall second, "
              f"simulated/wall = {args.hours * 3600 / wall:,.0f} (target >= 20,000 /s and >= 300)")
    if len(models) > 1:
        base = statistics.median(walls[models[0]])
        print("wall time relative to " + models[0] + ": " +
              ", ".join(f"{m} {statistics.median(walls[m]) / base:.3f}" for m in models[1:]))


if __name__ == "__main__":
    main()
