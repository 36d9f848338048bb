"""How much a prediction depends on the platform's microsecond-scale overheads.

The executor's wake-up and bookkeeping, the transport's latency, the receive thread's work and the
serialisation are calibrated in micro-benchmarks, and on a shared or busy machine they move by tens of
percent between calibrations minutes apart (docs/live.md). Most predictions barely notice; some sit
on an edge where a few tens of microseconds decide whether a woken thread takes a core before or
after another finishes, and then the latency changes regime (the encoder of a pinned Chain-MT queued
behind, or running beside, its preprocessing). :func:`overhead_sensitivity` re-runs a scenario with
each group of overheads divided and multiplied by a factor, one group at a time, and reports per
chain the range of the mean and p95 latency and which variant gave each end.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from rtsim.platform import LinearCost, Platform
from rtsim.scenario.model import Scenario

#: the overhead groups, each scaled as a whole
GROUPS = ("executor", "latency", "receive", "serialize")
EXECUTOR_FIELDS = ("wakeup_us", "rclcpp_wait_us", "rclcpp_dispatch_us", "rclpy_wait_us", "rclpy_dispatch_us")


def _lin(c: LinearCost, f: float) -> LinearCost:
    return c.model_copy(update={"fixed_us": c.fixed_us * f, "per_kib_us": c.per_kib_us * f})


def _has(platform: Platform, group: str) -> bool:
    """Whether ``group`` costs anything on ``platform`` (scaling nothing is no variant)."""
    t, e = platform.transport, platform.executor
    costs = {
        "executor": [getattr(e, k) for k in EXECUTOR_FIELDS],
        "latency": [t.inter_process.fixed_us, t.inter_process.per_kib_us,
                    t.intra_process.fixed_us, t.intra_process.per_kib_us],
        "receive": [] if t.receive is None else [t.receive.fixed_us, t.receive.per_kib_us],
        "serialize": [v for c in [*t.serialize.values(), *t.deserialize.values()] for v in (c.fixed_us, c.per_kib_us)],
    }[group]
    return any(v > 0 for v in costs)


def scaled_platform(platform: Platform, group: str, factor: float) -> Platform:
    """``platform`` with the overheads of ``group`` (one of :data:`GROUPS`) times ``factor``."""
    t, e = platform.transport, platform.executor
    if group == "executor":
        return platform.model_copy(update={"executor": e.model_copy(
            update={k: getattr(e, k) * factor for k in EXECUTOR_FIELDS})})
    if group == "latency":
        t = t.model_copy(update={"inter_process": _lin(t.inter_process, factor),
                                 "intra_process": _lin(t.intra_process, factor)})
    elif group == "receive":
        if t.receive is None:
            return platform
        t = t.model_copy(update={"receive": _lin(t.receive, factor)})
    elif group == "serialize":
        t = t.model_copy(update={"serialize": {k: _lin(c, factor) for k, c in t.serialize.items()},
                                 "deserialize": {k: _lin(c, factor) for k, c in t.deserialize.items()}})
    else:
        raise ValueError(f"unknown overhead group {group!r} (one of {', '.join(GROUPS)})")
    return platform.model_copy(update={"transport": t})


def _chains(summary: dict) -> dict:
    return {name: {"mean_ms": c["mean_ms"], "p95_ms": c["p95_ms"]} for name, c in summary["chains"].items()}


def overhead_sensitivity(scenario: Scenario, factor: float = 2.0, *, seed: int | None = None,
                         duration_s: float | None = None, base_dir: Path | None = None,
                         central: dict | None = None, progress: Callable[[str], None] | None = None) -> dict:
    """Simulate ``scenario`` with each overhead group of its platform divided and multiplied by
    ``factor`` (> 1), one group at a time (groups that cost nothing are skipped). ``central``: the
    unchanged run's summary if already computed. Returns ``{"factor", "groups" (those scaled),
    "variants": {NAME: {"chains": {CHAIN: {mean_ms, p95_ms}}, "output_hz"}}, "chains": {CHAIN:
    {"mean_ms": [lo, hi], "p95_ms": [lo, hi], "lowest_p95", "highest_p95"}}, "output_hz": [lo, hi]}``:
    the ranges over the variants and the unchanged run (named ``"as calibrated"``)."""
    from rtsim.engine import simulate

    if not factor > 1:
        raise ValueError(f"the factor must be above 1 (got {factor:g})")
    runs = []
    for group in GROUPS:
        if _has(scenario.platform, group):
            runs += [(f"{group} x{1 / factor:.3g}", group, 1 / factor), (f"{group} x{factor:.3g}", group, factor)]

    def run(sc):
        return simulate(sc, seed=seed, duration_s=duration_s, base_dir=base_dir).summary()

    variants = {"as calibrated": central if central is not None else run(scenario)}
    for i, (name, group, f) in enumerate(runs):
        if progress:
            progress(f"overhead sensitivity: {name} ({i + 1}/{len(runs)})")
        sc = scenario.model_copy(update={"platform": scaled_platform(scenario.platform, group, f)})
        variants[name] = run(sc)
    out = {"factor": factor, "groups": [g for g in GROUPS if _has(scenario.platform, g)],
           "variants": {n: {"chains": _chains(s), "output_hz": s["output_hz"]} for n, s in variants.items()},
           "chains": {}, "output_hz": [min(s["output_hz"] for s in variants.values()),
                                       max(s["output_hz"] for s in variants.values())]}
    for chain in variants["as calibrated"]["chains"]:
        vals = {n: s["chains"][chain] for n, s in variants.items() if s["chains"][chain]["count"]}
        if not vals:
            continue
        lo = min(vals, key=lambda n: vals[n]["p95_ms"])
        hi = max(vals, key=lambda n: vals[n]["p95_ms"])
        out["chains"][chain] = {"mean_ms": [min(v["mean_ms"] for v in vals.values()), max(v["mean_ms"] for v in vals.values())],
                                "p95_ms": [vals[lo]["p95_ms"], vals[hi]["p95_ms"]],
                                "lowest_p95": lo, "highest_p95": hi}
    return out
