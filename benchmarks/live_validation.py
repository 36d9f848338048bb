"""Live against simulated: Mono-ST, Mono-MT and Chain-MT of both detectors, on 1 and 2 cores.

For each configuration the simulator first predicts the backlog onset (the sustained output rate
under overload, 3x the nominal input); then live and simulated runs are made at 0.6x (below), 0.9x
(near) and 1.3x (above) the predicted onset, each live point twice (the live-vs-live spread is the
floor any prediction can be judged against). The live onset is the live sustained output rate at
the 1.3x point. The work is synthetic CPU burning shaped like the detectors' stages at reduced sizes
(x86 times: see STAGES_MS), with the GIL held or released as each stage does in the real detector.

    python benchmarks/live_validation.py            # the full study, two live runs per point (~7 min)
    python benchmarks/live_validation.py --quick    # one configuration, a smoke test
    python benchmarks/live_validation.py --calibrate --repeats 4   # calibrate first; 4 live runs per point (~14 min)

    python benchmarks/live_validation.py --report-from benchmarks/results/live-validation.json
                                                    # the page again from a stored study, no live runs
    python benchmarks/live_validation.py --report-from benchmarks/results/live-validation.json --resimulate
                                                    # and its simulations made again by the current model

Writes docs/live-validation.md, docs/live-validation-*.png and benchmarks/results/live-validation.json.
The page ends with how far each group of the platform's overheads, halved and doubled, moves the
below-onset predictions (``rtsim.engine.sensitivity``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rtsim.atomic_io import write_json_atomic  # noqa: E402
from rtsim.engine import simulate  # noqa: E402
from rtsim.live.calibrate import measure_background  # noqa: E402
from rtsim.live.results import live_result  # noqa: E402
from rtsim.live.runner import run_live  # noqa: E402
from rtsim.scenario.model import Scenario  # noqa: E402

PLATFORM = "x86-dev-live"
DURATION_S, WARMUP_S, SEED = 4.0, 0.5, 7
FRACTIONS = {"below": 0.6, "near": 0.9, "above": 1.3}
REPEATS = 2
NICE = -20  # live runs (and the background probe) at nice -20: other users' load barely reaches them

# reduced-size stage times on this machine (ms, lognormal with 10% std), GIL as in the detectors
STAGES_MS = {
    "bvae": [("rclpy.glue", 0.5, True), ("bvae.preprocess", 1.5, False), ("bvae.encode", 8.0, False),
             ("bvae.score", 0.5, True)],
    "of": [("rclpy.glue", 0.5, True), ("of.preprocess", 1.5, False), ("of.flow", 3.0, False),
           ("of.encode_h", 4.0, False), ("of.encode_v", 4.0, False), ("of.score", 0.5, True)],
}
FRAME_BYTES = 60_000  # a JPEG 640x480 frame
FLOW_BYTES = 64 * 1024  # one reduced flow field


def _seg(name, ms, gil):
    return {"name": name, "gil": gil, "ms": {"dist": "lognormal", "mean": ms, "std": 0.1 * ms}}


def scenario(detector: str, graph: str, cores: int, rate_hz: float, background: float | None = None,
             scheduler: dict | None = None, transport: dict | None = None, base: dict | None = None) -> Scenario:
    """One study configuration; graph ``chain-mt-pinned`` is Chain-MT with its last processes pinned
    to distinct cores (the preprocessing one left free). ``scheduler`` overrides fields of the
    platform's ``scheduler`` section (``{"runqueues": "per_core"}``), ``transport`` those of its
    ``transport`` section; ``base``: a whole platform mapping to start from instead of the
    :data:`PLATFORM` file (a stored study's ``platform``)."""
    stages = STAGES_MS[detector]
    pinned = graph == "chain-mt-pinned"
    graph = "chain-mt" if pinned else graph
    qos = {"history": "keep_last", "depth": 1, "reliability": "best_effort"}
    plat = {"base": PLATFORM, "cores": cores} if base is None else {**base, "cores": cores}
    if background:
        plat["background"] = {"threads_per_core": background}
    if scheduler:
        plat["scheduler"] = {**plat.get("scheduler", {}), **scheduler} if base is not None else dict(scheduler)
    if transport:
        plat["transport"] = {**plat.get("transport", {}), **transport} if base is not None else dict(transport)
    base = {"name": f"{detector}-{graph}-{cores}c", "platform": plat,
            "run": {"duration_s": DURATION_S, "warmup_s": WARMUP_S, "seed": SEED},
            "sources": [{"name": "camera", "topic": "/image", "rate_hz": rate_hz, "bytes": FRAME_BYTES}],
            "topics": {"/image": qos}}
    if graph in ("mono-st", "mono-mt"):
        ex = {"kind": "single_threaded"} if graph == "mono-st" else {"kind": "multi_threaded", "threads": cores}
        base["processes"] = [{"name": "detector", "runtime": "rclpy", "executor": ex, "nodes": [
            {"name": "detector", "callbacks": [{"name": "on_image", "subscribe": "/image",
                                                "work": [_seg(*s) for s in stages],
                                                "publish": [{"topic": "/ood/score", "bytes": 8}]}]}]}]
        base["chains"] = [{"name": "e2e", "from": "/image", "to": "detector/on_image"}]
    elif detector == "bvae":
        p1 = [_seg(*s) for s in stages[:3]]
        p2 = [_seg("rclpy.glue", 0.5, True), _seg(*stages[3])]
        base["processes"] = [
            _proc("preprocess_encode", "on_image", "/image", p1, [{"topic": "/bvae/latent", "bytes": 576,
                                                                   "payload": "python_list"}]),
            _proc("martingale", "on_latent", "/bvae/latent", p2, [{"topic": "/ood/score", "bytes": 8}])]
        base["topics"]["/bvae/latent"] = qos
        base["chains"] = [{"name": "e2e", "from": "/image", "to": "martingale/on_latent"}]
    else:
        p1 = [_seg(*s) for s in stages[:3]] + [_seg("rclpy.array_to_list", 0.7, True)] * 2
        flows = [{"topic": "/of/flow_h", "bytes": FLOW_BYTES, "payload": "python_list"},
                 {"topic": "/of/flow_v", "bytes": FLOW_BYTES, "payload": "python_list"}]
        enc = [_seg("rclpy.list_to_array", 0.7, True)]
        base["processes"] = [
            _proc("preprocess", "on_image", "/image", p1, flows),
            _proc("encoder_h", "on_flow", "/of/flow_h", enc + [_seg(*stages[3]), _seg(*stages[5])],
                  [{"topic": "/ood/score_h", "bytes": 8}]),
            _proc("encoder_v", "on_flow", "/of/flow_v", enc + [_seg(*stages[4]), _seg(*stages[5])],
                  [{"topic": "/ood/score_v", "bytes": 8}])]
        base["topics"]["/of/flow_h"] = qos
        base["topics"]["/of/flow_v"] = qos
        base["chains"] = [{"name": "e2e", "from": "/image", "to": "encoder_v/on_flow"}]
    if pinned:
        for k, proc in enumerate(base["processes"][1:]):
            proc["affinity"] = [k % cores]
    from rtsim.platform import platform_from_dict

    base["platform"] = platform_from_dict(base["platform"])
    return Scenario.model_validate(base)


def _proc(name, cb, topic, work, publish):
    return {"name": name, "runtime": "rclpy", "executor": {"kind": "single_threaded"},
            "nodes": [{"name": name, "callbacks": [{"name": cb, "subscribe": topic, "work": work,
                                                    "publish": publish}]}]}


def point_stats(summary: dict) -> dict:
    e2e = summary["chains"]["e2e"]
    return {"mean_ms": e2e["mean_ms"], "p95_ms": e2e["p95_ms"], "count": e2e["count"],
            "input_hz": summary["input_hz"], "output_hz": summary["output_hz"]}


def sim_point(sc: Scenario) -> dict:
    return point_stats(simulate(sc).summary())


def live_point(sc: Scenario, cores: list[int]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        load = os.getloadavg()[0]
        run = run_live(sc, tmp, cores=cores, nice=NICE)
        if run.interrupted:
            raise KeyboardInterrupt
        res = live_result(tmp)
        out = point_stats(res.summary())
        cb = res.measured_callbacks()
        out["load1"] = load
        out["background"] = res.meta["live"]["background"]["threads_per_core"]
        host = res.meta["live"].get("host_cpu") or {}
        out["others_cpu"] = host.get("others")
        out["ours_cpu"] = host.get("ours")
        out["exec_mean_ms"] = float(cb["exec_ns"].mean() / 1e6) if len(cb) else None
    return out


def point_sensitivity(entry: dict, label: str, platform: dict, factor: float = 2.0) -> dict:
    """One study point simulated on ``platform`` (a stored study's) as calibrated and with each
    overhead group divided and multiplied by ``factor`` (``rtsim.engine.sensitivity``), averaged over
    the live repeats' backgrounds as the study averages its simulations: ``{"central", "variants":
    {NAME: {mean_ms, p95_ms}}, "highest_p95", "range": {mean_ms: [lo, hi], p95_ms: [lo, hi]}}``."""
    from rtsim.engine.sensitivity import overhead_sensitivity

    p = entry["points"][label]
    per_run = [overhead_sensitivity(scenario(entry["detector"], entry["graph"], entry["cores"], p["rate_hz"],
                                             v.get("background"), base=platform), factor) for v in p["live"]]
    names = list(per_run[0]["variants"])
    fig = {n: {k: float(np.mean([r["variants"][n]["chains"]["e2e"][k] for r in per_run]))
               for k in ("mean_ms", "p95_ms")} for n in names}
    return {"central": fig["as calibrated"], "variants": fig,
            "highest_p95": max(names, key=lambda n: fig[n]["p95_ms"]),
            "range": {k: [min(f[k] for f in fig.values()), max(f[k] for f in fig.values())]
                      for k in ("mean_ms", "p95_ms")}}


TARGETS = {"mean_ms": 0.10, "p95_ms": 0.15}  # below the onset
SENSITIVE_POINTS = 5.0  # a prediction whose error moves by more than this over the variants


def band_errors(band: dict, live: dict) -> dict:
    """A :func:`point_sensitivity` band against the live ``{mean_ms, p95_ms}``: the errors as
    calibrated (``central``) and at the range's ends (``low``, ``high``), the range's ``width`` in
    points, and per metric missed as calibrated (beyond :data:`TARGETS`) whether some variant meets
    the target (``"edge"``) or none does (``"lacking"``)."""
    err = {k: rel(band["central"][k], live[k]) for k in TARGETS}
    lo = {k: rel(band["range"][k][0], live[k]) for k in TARGETS}
    hi = {k: rel(band["range"][k][1], live[k]) for k in TARGETS}
    misses = {k: ("edge" if any(abs(rel(v[k], live[k])) <= tol for v in band["variants"].values()) else "lacking")
              for k, tol in TARGETS.items() if abs(err[k]) > tol}
    return {"central": err, "low": lo, "high": hi, "width": {k: 100 * (hi[k] - lo[k]) for k in TARGETS},
            "misses": misses}


def sensitivity_lines(study: dict, factor: float = 2.0) -> list[str]:
    """The report's section on how far the below-onset predictions move with the overheads (each
    group x1/factor and x factor on the study's own platform), and which misses some variant meets."""
    if not study.get("platform"):
        return []
    rows, found = [], {"edge": [], "lacking": []}
    for e in study["results"]:
        b = point_sensitivity(e, "below", study["platform"], factor)
        lv = {k: float(np.mean([v[k] for v in e["points"]["below"]["live"]])) for k in TARGETS}
        be = band_errors(b, lv)
        err, lo, hi = be["central"], be["low"], be["high"]
        name = f"{e['detector']} {e['graph']} {e['cores']}c"
        if max(be["width"].values()) > SENSITIVE_POINTS:
            rows.append(f"| {e['detector']} | {e['graph']} | {e['cores']} | {_pct(err['mean_ms'])} | "
                        f"{_pct(lo['mean_ms'])} .. {_pct(hi['mean_ms'])} | {_pct(err['p95_ms'])} | "
                        f"{_pct(lo['p95_ms'])} .. {_pct(hi['p95_ms'])} | {b['highest_p95']} |")
        for k, kind in be["misses"].items():
            found[kind].append(f"{name} {k[:-3]}")
    edge, lacking = found["edge"], found["lacking"]
    out = ["## How far the overheads move the below-onset predictions", "",
           f"Each group of the study's platform overheads (executor, latency, receive, serialize) x{1 / factor:.3g} "
           f"and x{factor:.3g}, one at a time (`rtsim simulate --overhead-sensitivity`; "
           "`benchmarks/live_sensitivity.py` for the near points too). Configurations whose errors move by "
           "more than 5 points:", ""]
    if rows:
        out += ["| detector | graph | cores | mean error | range | p95 error | range | highest p95 from |",
                "|---|---|---|---|---|---|---|---|", *rows]
    else:
        out += ["none."]
    out += ["", f"- misses that some overhead variant meets (a prediction on an edge): {', '.join(edge) or 'none'}",
            f"- misses that no variant meets (something the model lacks): {', '.join(lacking) or 'none'}", ""]
    return out


def _mean_stats(points: list[dict]) -> dict:
    return {k: float(np.mean([p[k] for p in points])) for k in ("mean_ms", "p95_ms", "output_hz", "input_hz")}


def rel(a, b):
    return None if a is None or b is None or b == 0 else (a - b) / b


def run_study(configs, cores_avail, repeats: int = REPEATS) -> dict:
    results = []
    t_start = time.monotonic()
    for detector, graph, ncores in configs:
        cores = cores_avail[:ncores]
        from rtsim.live.runner import _autogroup_nice, _set_autogroup_nice

        old = _autogroup_nice()
        os.setpriority(os.PRIO_PROCESS, 0, NICE)
        _set_autogroup_nice(NICE)
        bg_now = measure_background(cores)["threads_per_core"]
        os.setpriority(os.PRIO_PROCESS, 0, 0)
        _set_autogroup_nice(old or 0)
        cap = sim_point(scenario(detector, graph, ncores, 400.0, bg_now))["output_hz"]
        entry = {"detector": detector, "graph": graph, "cores": ncores, "background_at_start": bg_now,
                 "rate_basis_hz": cap, "points": {}}
        for label, frac in FRACTIONS.items():
            rate = round(frac * cap, 2)
            lives = [live_point(scenario(detector, graph, ncores, rate), cores) for _ in range(repeats)]
            # the prediction for the conditions of each live run: its measured background load
            sims = [sim_point(scenario(detector, graph, ncores, rate, v["background"])) for v in lives]
            ideal = sim_point(scenario(detector, graph, ncores, rate))
            sim = _mean_stats(sims)
            entry["points"][label] = {"rate_hz": rate, "sim": sim, "sim_runs": sims, "sim_idle_host": ideal,
                                      "live": lives}

            def js(key, vals=lives):
                return ", ".join(f"{v[key]:.2f}" for v in vals)

            print(f"[{time.monotonic() - t_start:6.0f} s] {detector} {graph} {ncores}c {label} {rate:.1f} Hz: "
                  f"sim mean {sim['mean_ms']:.2f} p95 {sim['p95_ms']:.2f} (idle host {ideal['mean_ms']:.2f}) | "
                  f"live mean {js('mean_ms')} p95 {js('p95_ms')} | out {sim['output_hz']:.1f} / {js('output_hz')} | "
                  f"exec {js('exec_mean_ms')} | bg {js('background')} | others {js('others_cpu')} | "
                  f"load {lives[0]['load1']:.1f}", flush=True)
        above = entry["points"]["above"]
        live_onsets = [v["output_hz"] for v in above["live"]]
        entry["live_onset_hz"] = float(np.mean(live_onsets))
        entry["live_onset_spread"] = (max(live_onsets) - min(live_onsets)) / entry["live_onset_hz"]
        entry["sim_onset_hz"] = above["sim"]["output_hz"]
        entry["sim_onset_idle_host_hz"] = above["sim_idle_host"]["output_hz"]
        # diagnostic: the same prediction with the CPU share other programs actually took during the
        # overloaded runs as background (a duty-cycled thread per core busy that fraction of the time)
        taken = [scenario(detector, graph, ncores, above["rate_hz"], v["others_cpu"] or None) for v in above["live"]]
        entry["sim_onset_others_hz"] = float(np.mean([sim_point(sc)["output_hz"] for sc in taken]))
        results.append(entry)
    return {"results": results, "wall_s": time.monotonic() - t_start, "repeats": repeats}


def resimulate(study: dict, progress=print) -> dict:
    """``study`` with every simulation made again by the current engine, on the study's own stored
    platform (its calibration) and each live run's measured background; the live numbers and the
    rates that ran stay as measured."""
    plat = study["platform"]
    out = json.loads(json.dumps(study))
    for e in out["results"]:
        det, graph, cores = e["detector"], e["graph"], e["cores"]
        for p in e["points"].values():
            sims = [sim_point(scenario(det, graph, cores, p["rate_hz"], v.get("background"), base=plat))
                    for v in p["live"]]
            p["sim_runs"], p["sim"] = sims, _mean_stats(sims)
            p["sim_idle_host"] = sim_point(scenario(det, graph, cores, p["rate_hz"], base=plat))
        above = e["points"]["above"]
        e["sim_onset_hz"] = above["sim"]["output_hz"]
        e["sim_onset_idle_host_hz"] = above["sim_idle_host"]["output_hz"]
        e["sim_onset_others_hz"] = float(np.mean([
            sim_point(scenario(det, graph, cores, above["rate_hz"], v.get("others_cpu") or None, base=plat))["output_hz"]
            for v in above["live"]]))
        progress(f"re-simulated {det} {graph} {cores}c")
    out["resimulated"] = True
    return out


def _fmt(x, spec=".2f"):
    return "-" if x is None else format(x, spec)


def _pct(x):
    return "-" if x is None else f"{100 * x:+.1f}%"


def summarise(entry: dict) -> dict:
    """Errors of the simulated numbers against the mean of the live repeats, and the live spread."""
    out = {}
    for label, p in entry["points"].items():
        row = {}
        for k in ("mean_ms", "p95_ms", "output_hz"):
            lv = [v[k] for v in p["live"]]
            m = float(np.mean(lv))
            row[k] = {"sim": p["sim"][k], "live": m, "err": rel(p["sim"][k], m),
                      "spread": (max(lv) - min(lv)) / m if m else None}
        out[label] = row
    out["onset"] = {"sim": entry["sim_onset_hz"], "live": entry["live_onset_hz"],
                    "err": rel(entry["sim_onset_hz"], entry["live_onset_hz"]), "spread": entry["live_onset_spread"]}
    return out


def write_report(study: dict, out_md: Path, cmd: str, regenerated_from: str | None = None) -> None:
    """docs/live-validation.md and its plot for ``study``; ``regenerated_from``: the stored study file
    the page is written again from (no live runs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = study["results"]
    plat = study.get("platform") or {}
    lines = ["# Live against simulated (issue 7)", "",
             f"Produced by `{cmd}` in {study['wall_s'] / 60:.1f} min on `{study['host']}` "
             f"({study['cpu']}), load average before/after {study['load_before']:.2f} / {study['load_after']:.2f} "
             f"(2 cores shared with other developers). Platform `{PLATFORM}` "
             "(profiles/platforms/x86-dev-live.yaml, from `rtsim calibrate`"
             + (", run just before the study" if study.get("calibrated_first") else "") + "; scheduler "
             + ", ".join(f"{k} {v}" for k, v in plat.get("scheduler", {}).items()
                         if k in ("runqueues", "wakeup", "wakeup_granularity_ms"))
             + ("; a receive thread per subscribing process" if (plat.get("transport") or {}).get("receive") else "")
             + "). Live runs at nice "
             f"{NICE} (so that other users' CPU-bound programs barely reach them; the background probe, "
             "at the same niceness, measures what does and the simulation includes it). Each live point ran "
             f"{DURATION_S:g} s ({WARMUP_S:g} s warm-up trimmed), {study.get('repeats', REPEATS)} times; the simulation uses the same "
             "seed, hence the same sampled execution times."
             + (f" This page was written again from {regenerated_from} (`python benchmarks/live_validation.py "
                f"--report-from {regenerated_from}" + (" --resimulate" if study.get("resimulated") else "")
                + "`, no live runs)." if regenerated_from else "")
             + (" Its simulations were made again by the current model, on the study's stored platform (its "
                "calibration) and each live run's measured background; the live numbers are the study's."
                if study.get("resimulated") else ""), "",
             "Errors are (simulated - live) / live, live = mean of the repeats; spread = (max - min) / mean of "
             "the live repeats, the floor any prediction is judged against. Targets below the onset: "
             "mean within 10%, p95 within 15%; onset within 10%.", "",
             "## Backlog onset (sustained output rate under overload)", "",
             "Others' CPU share: the fraction of the run's cores' time that went to other programs during "
             "the overloaded (1.3x) live runs (/proc/stat busy time minus the run's own CPU time); the last two "
             "columns simulate those runs again with that share as `platform.background` (a diagnostic of "
             "where the CPU went, not a prediction: the share is known only after the run).", "",
             "| detector | graph | cores | simulated Hz | live Hz | error | live spread | others' CPU share | "
             "simulated with that share Hz | error |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    sums = [summarise(e) for e in res]
    for e, s in zip(res, sums, strict=True):
        o = s["onset"]
        oth = [v.get("others_cpu") for v in e["points"]["above"]["live"] if v.get("others_cpu") is not None]
        lines.append(f"| {e['detector']} | {e['graph']} | {e['cores']} | {o['sim']:.1f} | {o['live']:.1f} | "
                     f"{_pct(o['err'])} | {_pct(o['spread'])} | {_fmt(np.mean(oth) if oth else None)} | "
                     f"{e['sim_onset_others_hz']:.1f} | {_pct(rel(e['sim_onset_others_hz'], o['live']))} |")
    lines += ["", "## End-to-end latency", "",
              "| detector | graph | cores | point | rate Hz | sim mean ms | live mean ms | error | spread | "
              "sim p95 ms | live p95 ms | error | spread | sim out Hz | live out Hz |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e, s in zip(res, sums, strict=True):
        for label, p in e["points"].items():
            r = s[label]
            lines.append(f"| {e['detector']} | {e['graph']} | {e['cores']} | {label} | {p['rate_hz']:.1f} | "
                         f"{_fmt(r['mean_ms']['sim'])} | {_fmt(r['mean_ms']['live'])} | {_pct(r['mean_ms']['err'])} | "
                         f"{_pct(r['mean_ms']['spread'])} | {_fmt(r['p95_ms']['sim'])} | {_fmt(r['p95_ms']['live'])} | "
                         f"{_pct(r['p95_ms']['err'])} | {_pct(r['p95_ms']['spread'])} | "
                         f"{_fmt(r['output_hz']['sim'], '.1f')} | {_fmt(r['output_hz']['live'], '.1f')} |")
    below = [s["below"] for s in sums]
    ok_mean = sum(1 for b in below if b["mean_ms"]["err"] is not None and abs(b["mean_ms"]["err"]) <= 0.10)
    ok_p95 = sum(1 for b in below if b["p95_ms"]["err"] is not None and abs(b["p95_ms"]["err"]) <= 0.15)
    ok_on = sum(1 for s in sums if s["onset"]["err"] is not None and abs(s["onset"]["err"]) <= 0.10)
    lines += ["", "## Verdict", "",
              f"- below the onset, mean within 10%: {ok_mean} of {len(sums)} configurations",
              f"- below the onset, p95 within 15%: {ok_p95} of {len(sums)}",
              f"- onset within 10%: {ok_on} of {len(sums)}", ""]
    print("overhead sensitivity of the below-onset points (simulation only, about 15 s)", flush=True)
    lines += sensitivity_lines(study)
    # plots: latency against rate, one panel per configuration
    n = len(res)
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False)
    for ax, e in zip(axes.flat, res, strict=False):
        rates = [p["rate_hz"] for p in e["points"].values()]
        ax.plot(rates, [p["sim"]["mean_ms"] for p in e["points"].values()], "o-", label="sim mean")
        ax.plot(rates, [p["sim"]["p95_ms"] for p in e["points"].values()], "s--", label="sim p95")
        for k, p in enumerate(e["points"].values()):
            ax.plot([p["rate_hz"]] * len(p["live"]), [v["mean_ms"] for v in p["live"]], "kx",
                    label="live mean" if k == 0 else None)
            ax.plot([p["rate_hz"]] * len(p["live"]), [v["p95_ms"] for v in p["live"]], "r+",
                    label="live p95" if k == 0 else None)
        ax.axvline(e["sim_onset_hz"], color="grey", lw=0.8)
        ax.axvline(e["live_onset_hz"], color="red", lw=0.8, ls=":")
        ax.set_title(f"{e['detector']} {e['graph']} {e['cores']} core(s)", fontsize=9)
        ax.set_xlabel("input Hz")
        ax.set_ylabel("e2e ms")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    png = out_md.with_name(out_md.stem + "-latency.png")
    fig.savefig(png, dpi=90)
    lines += [f"![latency against input rate]({png.name})", "",
              "Grey line: simulated onset; red dotted: live onset.", "",
              "What the misses are and what they taught: docs/live.md, \"Issue 7 note\".", ""]
    out_md.write_text("\n".join(lines) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one configuration (bvae mono-st, 1 core)")
    ap.add_argument("--only", default=None, help="detector:graph:cores, comma separated")
    ap.add_argument("--repeats", type=int, default=REPEATS, metavar="N",
                    help=f"live runs per point (default {REPEATS}); some points are bimodal from run to run "
                         "(docs/live.md, 'Issue 7 note'), which two runs can miss")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "live-validation.md")
    ap.add_argument("--calibrate", action="store_true",
                    help="first run rtsim calibrate on the study's cores (at the study's niceness) and merge it into "
                         f"profiles/platforms/{PLATFORM}.yaml, so that the simulations use this hour's costs")
    ap.add_argument("--report-from", type=Path, default=None, metavar="JSON",
                    help="no live runs: write the report (--out) again from a stored study")
    ap.add_argument("--resimulate", action="store_true",
                    help="with --report-from: simulate the stored study's points again with the current model "
                         "(its own stored platform), keeping its live numbers")
    args = ap.parse_args()
    if args.resimulate and args.report_from is None:
        ap.error("--resimulate needs --report-from JSON (a stored study)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.report_from is not None:
        study = json.loads(args.report_from.read_text())
        if args.resimulate:
            study = resimulate(study, progress=lambda m: print(m, flush=True))
        src = args.report_from.resolve()
        src = src.relative_to(ROOT) if src.is_relative_to(ROOT) else src
        write_report(study, args.out, "python benchmarks/live_validation.py"
                     + (" --calibrate" if study.get("calibrated_first") else "")
                     + (f" --repeats {study['repeats']}" if study.get("repeats", REPEATS) != REPEATS else ""),
                     regenerated_from=str(src))
        print(f"wrote {args.out} (and its plot) from {args.report_from}")
        return
    import socket

    from rtsim.live.calibrate import _cpu_model

    cores_avail = sorted(os.sched_getaffinity(0))
    if args.only:
        configs = [(d, g, int(c)) for d, g, c in (x.split(":") for x in args.only.split(","))]
    elif args.quick:
        configs = [("bvae", "mono-st", 1)]
    else:
        configs = [(d, g, c) for c in (1, 2) for d in ("bvae", "of") for g in ("mono-st", "mono-mt", "chain-mt")]
        configs += [("bvae", "chain-mt-pinned", 2), ("of", "chain-mt-pinned", 2)]
    configs = [c for c in configs if c[2] <= len(cores_avail)]
    calibration = None
    if args.calibrate:
        from rtsim.live.calibrate import calibrate_host, merge_into_platform_file, write_calibration

        calibration = calibrate_host(cores_avail[:2], nice=NICE, progress=lambda s: print(f"calibrate: {s}", flush=True))
        cal_path = write_calibration(calibration, ROOT / "profiles" / "measurements" / "x86-dev-calibration.json")
        plat_path = merge_into_platform_file(calibration, ROOT / "profiles" / "platforms" / f"{PLATFORM}.yaml")
        print(f"wrote {cal_path} and merged it into {plat_path}", flush=True)
    from rtsim.platform import load_platform

    platform_used = load_platform(PLATFORM).model_dump(mode="json")
    load0 = os.getloadavg()[0]
    if args.repeats < 2:
        ap.error("--repeats must be at least 2 (the live-vs-live spread needs two runs)")
    study = run_study(configs, cores_avail, args.repeats)
    study.update({"host": socket.gethostname(), "cpu": _cpu_model(), "load_before": load0,
                  "load_after": os.getloadavg()[0], "configs": configs, "platform": platform_used,
                  "calibrated_first": calibration is not None})
    cmd = "python benchmarks/live_validation.py" + (" --calibrate" if args.calibrate else "") + \
        (" --quick" if args.quick else "") + (f" --only {args.only}" if args.only else "") + \
        (f" --repeats {args.repeats}" if args.repeats != REPEATS else "")
    results_dir = ROOT / "benchmarks" / "results"
    results_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(results_dir / (args.out.stem + ".json"), study, indent=1)
    write_report(study, args.out, cmd)
    print(f"wrote {args.out} and {results_dir / (args.out.stem + '.json')}")


if __name__ == "__main__":
    main()
