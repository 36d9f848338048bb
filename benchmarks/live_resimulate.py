"""Re-simulate the live validation study with another CPU scheduler model, without running live.

Reads the live numbers a run of benchmarks/live_validation.py stored (benchmarks/results/
live-validation.json), rebuilds every configuration's scenario with live_validation.scenario() at the
rates that were run live, each with the background load measured during its live run (as the study
did), and simulates it once with the scheduler model the study used (``runqueues: global``) and once
with Linux's per-core runqueues (``runqueues: per_core`` and the kernel's default migration cost and
balance interval). Compares both with the live numbers: the onset (output rate at the 1.3x point) and
the mean and p95 end-to-end latency at the 0.6x (below) and 0.9x (near) points. A third model adds
EEVDF's wake-up and slice rules to the per-core runqueues (``wakeup: eevdf``, kernel defaults); its
table sets it beside per_core with CFS's rules. These three are the earlier models (inter-process
delivery a pure delay, the default wake-up granularity). A fourth, "calibrated", is the platform file
as ``rtsim calibrate`` writes it now: per-core runqueues, a receive thread per subscribing process
(``transport.receive``) and the measured wake-up preemption (``wakeup_granularity_ms: 0``), with
Linux's placement under load (``slices_at_ticks``, ``cache_nice_tries``, ``idle_scan: sis_util``,
``newidle: proportional``), this guest kernel's vCPU packing (``wake_pack``) and the hand-over on the
writer's core (``handover_next``, ``protect_writer_slice``; ``transport.local_handover`` stays);
"calibrated, earlier placement" is the same without those seven.

A second table is a diagnostic, not a model: the onset if a waking thread always preempted the
running one unless it had run more (the scheduler's wake-up granularity set below zero, which no
platform file can do), with each runqueue model. It asks whether the misses are about wake-up
preemption (EEVDF preempts at once where CFS waited for a granularity) rather than runqueues.

    python benchmarks/live_resimulate.py [--live benchmarks/results/live-validation.json] [--json OUT]

Prints Markdown tables; --json writes every number.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.live_validation import point_stats, rel, scenario  # noqa: E402
from rtsim.atomic_io import write_json_atomic  # noqa: E402
from rtsim.engine import Simulation  # noqa: E402

#: the models compared, as overrides of the platform file's scheduler and transport sections
#: (everything else comes from the file). The first three are the earlier models: no receive thread
#: (delivery a pure delay) and the default wake-up granularity; "calibrated" is the file as
#: ``rtsim calibrate`` wrote it (per_core, a receive thread per process, the measured wake-up
#: preemption).
EARLIER_PLACEMENT = {"slices_at_ticks": False, "cache_nice_tries": None, "idle_scan": "always",
                     "newidle": "always", "wake_pack": None, "handover_next": False, "protect_writer_slice": False}
EARLIER = {"wakeup_granularity_ms": 1.0, **EARLIER_PLACEMENT}
NO_RECEIVE = {"receive": None}
MODELS = {"global": ({"runqueues": "global", **EARLIER}, NO_RECEIVE),
          "per_core": ({"runqueues": "per_core", **EARLIER}, NO_RECEIVE),
          "per_core eevdf": ({"runqueues": "per_core", "wakeup": "eevdf", **EARLIER}, NO_RECEIVE),
          "calibrated, earlier placement": (EARLIER_PLACEMENT, {}),
          "calibrated": ({}, {})}
#: diagnostics: (scheduler fields, transport fields, a waking thread preempts at once)
DIAGNOSTICS = {"global, wake-up preempts": ({"runqueues": "global", **EARLIER}, NO_RECEIVE, True),
               "per_core, wake-up preempts": ({"runqueues": "per_core", **EARLIER}, NO_RECEIVE, True)}
POINTS = ("below", "near", "above")
KEYS = ("mean_ms", "p95_ms", "output_hz", "ours_cpu", "exec_mean_ms")


def sim_point(sc, preempt_at_once: bool = False) -> dict:
    sim = Simulation(sc)
    if preempt_at_once:
        sim.cpu.wakeup_granularity_ns = -1  # preempt unless the waking thread has run more
    res = sim.run()
    out = point_stats(res.summary())
    out["ours_cpu"] = float(np.mean(res.core_utilisation))
    out["exec_mean_ms"] = float(res.measured_callbacks()["exec_ns"].mean() / 1e6)
    return out


def resimulate(entry: dict, scheduler: dict, points=POINTS, preempt_at_once: bool = False,
               transport: dict | None = None) -> dict:
    """The study's simulated numbers for one configuration under ``scheduler`` (and ``transport``)
    overrides: per point, the mean over the live repeats of a simulation with that repeat's measured
    background."""
    out = {}
    for label in points:
        p = entry["points"][label]
        runs = [sim_point(scenario(entry["detector"], entry["graph"], entry["cores"], p["rate_hz"],
                                   v.get("background"), scheduler=scheduler, transport=transport), preempt_at_once)
                for v in p["live"]]
        out[label] = {k: float(np.mean([r[k] for r in runs])) for k in KEYS}
    return out


def live_numbers(entry: dict) -> dict:
    out = {}
    for label in POINTS:
        lv = entry["points"][label]["live"]
        out[label] = {k: float(np.mean([v[k] for v in lv])) for k in ("mean_ms", "p95_ms", "output_hz", "exec_mean_ms")}
        ours = [v.get("ours_cpu") for v in lv if v.get("ours_cpu") is not None]
        out[label]["ours_cpu"] = float(np.mean(ours)) if ours else None
    return out


def _pct(x):
    return "-" if x is None else f"{100 * x:+.1f}%"


def compare_table(rows: list[dict], a: str, b: str, points=("below", "near"), names: tuple | None = None) -> list[str]:
    """Models ``a`` and ``b`` side by side against live: the onset, the busy share at 1.3x and the
    mean and p95 errors at ``points``. ``names``: (long a, long b, short a, short b) column labels."""
    la, lb, sa, sb = names or (a, b, a, b)
    cols = [f"{p} {k} err {sa} / {sb}" for p in points for k in ("mean", "p95")]
    lines = [f"| configuration | onset live Hz | {la} Hz | error | {lb} Hz | error | "
             f"busy at 1.3x live / {sa} / {sb} | " + " | ".join(cols) + " |",
             "|---|---|---|---|---|---|---|" + "---|" * len(cols)]
    for r in rows:
        lv, ma, mb = r["live"], r[a], r[b]
        busy = "-" if lv["above"]["ours_cpu"] is None else f"{lv['above']['ours_cpu']:.2f}"
        lines.append(
            f"| {r['detector']} {r['graph']} {r['cores']}c | {lv['above']['output_hz']:.1f} | "
            f"{ma['above']['output_hz']:.1f} | {_pct(rel(ma['above']['output_hz'], lv['above']['output_hz']))} | "
            f"{mb['above']['output_hz']:.1f} | {_pct(rel(mb['above']['output_hz'], lv['above']['output_hz']))} | "
            f"{busy} / {ma['above']['ours_cpu']:.2f} / {mb['above']['ours_cpu']:.2f} | " +
            " | ".join(f"{_pct(rel(ma[p][k], lv[p][k]))} / {_pct(rel(mb[p][k], lv[p][k]))}"
                       for p in points for k in ("mean_ms", "p95_ms")) + " |")
    return lines


def diagnostic_table(rows: list[dict]) -> list[str]:
    names = list(DIAGNOSTICS)
    lines = ["| configuration | onset live Hz | " + " | ".join(f"{n} Hz | error" for n in names) +
             " | busy at 1.3x live / " + " / ".join(names) + " |",
             "|---|---|" + "---|---|" * len(names) + "---|"]
    for r in rows:
        lv = r["live"]["above"]
        cells = []
        for n in names:
            d = r["diagnostics"][n]["above"]
            cells.append(f"{d['output_hz']:.1f} | {_pct(rel(d['output_hz'], lv['output_hz']))}")
        busy = "-" if lv["ours_cpu"] is None else f"{lv['ours_cpu']:.2f}"
        lines.append(f"| {r['detector']} {r['graph']} {r['cores']}c | {lv['output_hz']:.1f} | " + " | ".join(cells) +
                     f" | {busy} / " + " / ".join(f"{r['diagnostics'][n]['above']['ours_cpu']:.2f}" for n in names) + " |")
    return lines


def platform_snapshot() -> dict:
    """The platform file the simulations started from (so that a stored re-simulation can be redone)."""
    from benchmarks.live_validation import PLATFORM
    from rtsim.platform import load_platform

    return load_platform(PLATFORM).model_dump(mode="json")


def verdict(rows: list[dict]) -> list[str]:
    lines = []
    for model in MODELS:
        def within(label, key, tol, m=model):
            return sum(1 for r in rows if abs(rel(r[m][label][key], r["live"][label][key])) <= tol)

        lines.append(f"- {model}: onset within 5% {within('above', 'output_hz', 0.05)} of {len(rows)}, within 10% "
                     f"{within('above', 'output_hz', 0.10)}; below mean within 10% {within('below', 'mean_ms', 0.10)}, "
                     f"below p95 within 15% {within('below', 'p95_ms', 0.15)}; near mean within 10% "
                     f"{within('near', 'mean_ms', 0.10)}, near p95 within 15% {within('near', 'p95_ms', 0.15)}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--live", type=Path, default=ROOT / "benchmarks" / "results" / "live-validation-quiet1.json",
                    help="the live study to compare with (default: the first quiet study, the one the docs quote)")
    ap.add_argument("--json", type=Path, default=None, help="write every number here")
    args = ap.parse_args()
    raw = args.live.read_bytes()
    study = json.loads(raw)
    rows = []
    for entry in study["results"]:
        row = {"detector": entry["detector"], "graph": entry["graph"], "cores": entry["cores"],
               "live": live_numbers(entry)}
        for model, (sched, tr) in MODELS.items():
            row[model] = resimulate(entry, sched, transport=tr)
        row["diagnostics"] = {n: resimulate(entry, sched, ("above",), at_once, transport=tr)
                              for n, (sched, tr, at_once) in DIAGNOSTICS.items()}
        rows.append(row)
        print(f"{entry['detector']} {entry['graph']} {entry['cores']}c: onset live {row['live']['above']['output_hz']:.1f}"
              + "".join(f" {m} {row[m]['above']['output_hz']:.1f}" for m in MODELS), file=sys.stderr, flush=True)
    lines = [f"Live numbers: {args.live.name} (sha256 {hashlib.sha256(raw).hexdigest()[:12]}, live run load average "
             f"{study.get('load_before', float('nan')):.2f} / {study.get('load_after', float('nan')):.2f}).", "",
             *compare_table(rows, "global", "per_core"), "", "EEVDF wake-up (per_core):", "",
             *compare_table(rows, "per_core", "per_core eevdf", ("near",),
                            ("per_core cfs", "per_core eevdf", "cfs", "eevdf")), "",
             "Calibrated (the platform file: per_core, receive threads, measured wake-up preemption):", "",
             *compare_table(rows, "per_core", "calibrated"), "",
             "Placement under load (slices at ticks, cache_nice_tries, SIS_UTIL wake-up placement, proportional newly idle balance):", "",
             *compare_table(rows, "calibrated, earlier placement", "calibrated", names=(
                 "calibrated, earlier placement", "calibrated", "earlier", "now")), "", *verdict(rows), "",
             "Diagnostic (not a model):", "", *diagnostic_table(rows)]
    print("\n".join(lines))
    if args.json:
        write_json_atomic(args.json, {"live_file": args.live.name, "sha256": hashlib.sha256(raw).hexdigest(),
                                      "platform": platform_snapshot(),
                                      "models": {m: {"scheduler": s, "transport": t} for m, (s, t) in MODELS.items()},
                                      "diagnostics": {n: {"scheduler": s, "transport": t, "preempt_at_once": a}
                                                      for n, (s, t, a) in DIAGNOSTICS.items()},
                                      "rows": rows}, indent=1)
        print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
