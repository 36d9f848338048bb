"""One point of the live validation study run live many times: how far live runs differ from each other.

The study runs each point twice, which gives the live-vs-live spread it judges predictions against.
Some points are bimodal from run to run: in the pinned optical-flow Chain-MT the unpinned
preprocessing settles, for a whole run, either beside the second encoder (then its two sends leave
back to back) or beside the first, whose receive thread and encoder then take its core between the
two sends in a share of the frames (the second flow leaves a slice later). Two runs can both land
in one mode. This script runs the point N times and prints, per run, the end-to-end mean and p95,
the share of frames preprocessing started on the first encoder's core and the share whose second
flow left more than 0.5 ms after the first; then the mean over runs, the spread and the simulated
error against that mean (same scenario, seed and platform as the study).

    PYTHONPATH=. python benchmarks/live_repeat.py [--point of:chain-mt-pinned:0.6] [--runs 8] [--json OUT]

``--point DETECTOR:GRAPH:FRACTION`` (the fraction of the predicted onset, as the study's points;
2 cores). About 5 s per run.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from live_validation import NICE, scenario, sim_point  # noqa: E402

from rtsim.atomic_io import write_json_atomic  # noqa: E402
from rtsim.live.results import live_result  # noqa: E402
from rtsim.live.runner import run_live  # noqa: E402

CORES = 2


def run_once(sc, cores: list[int]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        run = run_live(sc, tmp, cores=cores, nice=NICE)
        if run.interrupted:
            raise KeyboardInterrupt
        e2e = live_result(tmp).summary()["chains"]["e2e"]
        tr = pd.read_csv(Path(tmp) / "trace.csv", dtype={"topic": str, "process": str})
    first_proc = sc.processes[0].name
    starts = tr[(tr["event"] == "callback_start") & (tr["process"] == first_proc)]
    out = {"mean_ms": e2e["mean_ms"], "p95_ms": e2e["p95_ms"],
           "first_on_core0": float((starts["cpu"] == cores[0]).mean()) if len(starts) else None,
           "second_send_late": None}
    pub = tr[tr["event"] == "publish"]
    topics = [t for t, _n, _p in _publishes(sc)]
    if len(topics) >= 2:  # a process that publishes two topics in one callback (the OF preprocessing)
        a = pub[pub["topic"] == topics[0]]["time_ns"].to_numpy()
        b = pub[pub["topic"] == topics[1]]["time_ns"].to_numpy()
        n = min(len(a), len(b))
        out["second_send_late"] = float(((b[:n] - a[:n]) > 500_000).mean()) if n else None
    return out


def _publishes(sc):
    cb = sc.processes[0].nodes[0].callbacks[0]
    return [(p.topic, p.bytes, p.payload) for p in cb.publish]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--point", default="of:chain-mt-pinned:0.6", help="DETECTOR:GRAPH:FRACTION of the onset")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--json", type=Path, default=None, help="write every number here")
    args = ap.parse_args()
    det, graph, frac = args.point.split(":")
    if args.runs < 2:
        ap.error("--runs must be at least 2")
    cores = sorted(os.sched_getaffinity(0))[:CORES]
    if len(cores) < CORES:
        ap.error(f"needs {CORES} cores, this process may use {len(cores)}")
    cap = sim_point(scenario(det, graph, CORES, 400.0))["output_hz"]
    rate = round(float(frac) * cap, 2)
    sc = scenario(det, graph, CORES, rate)
    sim = sim_point(sc)
    print(f"{det} {graph} {CORES} cores at {rate} Hz ({frac} x the predicted onset {cap:.1f} Hz), "
          f"{args.runs} live runs at nice {NICE}; simulated mean {sim['mean_ms']:.2f} ms, p95 {sim['p95_ms']:.2f} ms",
          flush=True)
    t0 = time.monotonic()
    runs = []
    for i in range(args.runs):
        r = run_once(sc, cores)
        runs.append(r)
        late = "-" if r["second_send_late"] is None else f"{100 * r['second_send_late']:.0f} %"
        print(f"[{time.monotonic() - t0:5.0f} s] run {i + 1}: mean {r['mean_ms']:.2f} p95 {r['p95_ms']:.2f} ms | "
              f"{sc.processes[0].name} started on core {cores[0]} in {100 * r['first_on_core0']:.0f} % | "
              f"second send late in {late}", flush=True)
    df = pd.DataFrame(runs)
    summary = {}
    for key in ("mean_ms", "p95_ms"):
        m = float(df[key].mean())
        summary[key] = {"live_mean": m, "live_min": float(df[key].min()), "live_max": float(df[key].max()),
                        "spread": float((df[key].max() - df[key].min()) / m), "sim": sim[key],
                        "err": float(sim[key] / m - 1.0)}
        print(f"{key.removesuffix('_ms')}: live {m:.2f} ms over {args.runs} runs ({summary[key]['live_min']:.2f} .. "
              f"{summary[key]['live_max']:.2f}, spread {100 * summary[key]['spread']:.1f} %); simulated "
              f"{sim[key]:.2f} ({100 * summary[key]['err']:+.1f} %)")
    if df["first_on_core0"].notna().all() and len(df) > 2:
        r = float(np.corrcoef(df["first_on_core0"], df["p95_ms"])[0, 1])
        print(f"correlation over runs of the first process's share on core {cores[0]} with the p95: {r:+.2f}")
        summary["core0_p95_correlation"] = r
    if args.json:
        write_json_atomic(args.json, {"point": {"detector": det, "graph": graph, "fraction": float(frac),
                                                "rate_hz": rate, "cores": cores},
                                      "command": "python benchmarks/live_repeat.py --point "
                                                 f"{args.point} --runs {args.runs}",
                                      "sim": sim, "runs": runs, "summary": summary}, indent=1)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
