"""Live with the real detector stages against the simulation, from profiles and replayed.

The beta-VAE (config M, f32) and the optical-flow detector (config S, f32), Mono-ST on one core,
Mono-MT (rclpy's multi-threaded executor, a thread per core) and Chain-MT as two processes on two
cores: the live run executes the real stages on generated JPEG
frames (``meta.live``). Two simulations per point: one draws the stages' CPU times from the committed
profiles (profiles/x86-dev/*.csv, column ``cpu_ms``: the prediction a user makes before deploying);
the other replays, in order, the CPU time each callback instance took in that live run (its cost
records in extra.csv), which leaves only the executor, scheduling and transport model to judge. Each
point (0.6x and 1.3x the simulated onset) runs live twice, at nice -20.

    python benchmarks/live_real_stages.py     # about 3 min

Writes docs/live-real-stages.md and benchmarks/results/live-real-stages.json.
"""

from __future__ import annotations

import copy
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rtsim.atomic_io import atomic_open, write_json_atomic  # noqa: E402
from rtsim.engine import simulate  # noqa: E402
from rtsim.live.results import live_result, live_work_costs  # noqa: E402
from rtsim.live.runner import run_live  # noqa: E402
from rtsim.platform import platform_from_dict  # noqa: E402
from rtsim.profiles import time_model_for  # noqa: E402
from rtsim.scenario.model import Scenario  # noqa: E402

DETECTORS = [("bvae", "M"), ("of", "S")]
STAGES = {"bvae": ["bvae.preprocess", "bvae.encode", "bvae.score"],
          "of": ["of.preprocess", "of.flow", "of.encode_h", "of.encode_v", "of.score"]}
#: Chain-MT with two processes: the first stages, then the rest on their outputs (the optical-flow
#: score takes both encodings, so its encoders stay with it)
SPLIT = {"bvae": 2, "of": 2}
#: (graph, cores): Mono-ST on one core, Mono-MT and Chain-MT across two
GRAPHS = [("mono-st", 1), ("mono-mt", 2), ("chain-mt", 2)]
GIL = {"bvae.score": True, "of.score": True}
DURATION_S, WARMUP_S, REPEATS, NICE = 5.0, 1.0, 2, -20
FRAMES, SEED = 32, 3
QOS = {"history": "keep_last", "depth": 1, "reliability": "best_effort"}


def profile_path(detector: str, config: str) -> str:
    return str(ROOT / "profiles" / "x86-dev" / f"{detector}-{config}-f32.csv")


def _work(detector: str, config: str, stages: list[str]) -> list[dict]:
    return [{"name": s, "gil": GIL.get(s, False),
             "ms": {"profile": profile_path(detector, config), "stage": s, "column": "cpu_ms"}} for s in stages]


def _callback_proc(name: str, cb: str, topic: str, work: list[dict], publish: dict) -> dict:
    return {"name": name, "runtime": "rclpy", "nodes": [{"name": name, "callbacks": [
        {"name": cb, "subscribe": topic, "work": work, "publish": [publish]}]}]}


def scenario_dict(detector: str, config: str, graph: str, cores: int, rate: float, mid_bytes: int,
                  frame_bytes: int) -> dict:
    """The study's scenario: the stages' CPU times from the committed profile; ``meta.live`` makes
    the live runner execute the real stages. ``frame_bytes``: the camera's JPEG size, ``mid_bytes``:
    Chain-MT's message between its processes."""
    stages = STAGES[detector]
    data = {"name": f"{detector}-{config}-{graph}-real",
            "platform": {"base": "x86-dev-live", "cores": cores},
            "run": {"duration_s": DURATION_S, "warmup_s": WARMUP_S, "seed": SEED},
            "sources": [{"name": "camera", "topic": "/image", "rate_hz": rate, "bytes": frame_bytes}],
            "topics": {"/image": dict(QOS)},
            "meta": {"live": {"detector": detector, "config": config, "frames": FRAMES}}}
    score = {"topic": "/ood/score", "bytes": 8}
    if graph in ("mono-st", "mono-mt"):
        data["processes"] = [_callback_proc("detector", "on_image", "/image", _work(detector, config, stages), score)]
        if graph == "mono-mt":  # rclpy's MultiThreadedExecutor, a thread per core (the callback's group default)
            data["processes"][0]["executor"] = {"kind": "multi_threaded", "threads": cores}
        data["chains"] = [{"name": "e2e", "from": "/image", "to": "detector/on_image"}]
    else:
        k = SPLIT[detector]
        data["processes"] = [
            _callback_proc("front", "on_image", "/image", _work(detector, config, stages[:k]),
                           {"topic": "/mid", "bytes": mid_bytes}),
            _callback_proc("back", "on_mid", "/mid", _work(detector, config, stages[k:]), score)]
        data["topics"]["/mid"] = dict(QOS)
        data["chains"] = [{"name": "e2e", "from": "/image", "to": "back/on_mid"}]
    return data


def scenario(data: dict) -> Scenario:
    data = copy.deepcopy(data)
    data["platform"] = platform_from_dict(data["platform"])
    return Scenario.model_validate(data)


def frame_bytes() -> int:
    """The mean size of the JPEG frames the live sources publish (the runner's frames for this seed)."""
    from detectors.data import encode_jpeg, generate_run

    return int(np.mean([len(encode_jpeg(f)) for f in generate_run(0, 0, FRAMES, SEED)]))


def mid_message_bytes(detector: str, config: str) -> int:
    """What Chain-MT's first process publishes, pickled: its stages' outputs for a real frame, once
    the flow stage's stack is full."""
    from detectors.data import encode_jpeg, generate_run
    from detectors.genes import PAPER_CONFIGS
    from detectors.stages import build_stages, run_stages

    stages = build_stages(detector, PAPER_CONFIGS[detector][config], "f32")[:SPLIT[detector]]
    for frame in generate_run(0, 0, 8, 0):  # the flow stage fills its stack over the first frames
        out = run_stages(stages, encode_jpeg(frame))
    out.pop("frame", None)
    return len(pickle.dumps(out, protocol=pickle.HIGHEST_PROTOCOL))


def replayed(data: dict, costs: dict) -> dict:
    """``data`` with each callback's stages replaying the CPU time its instances took in a live run
    (``costs``: :func:`rtsim.live.results.live_work_costs` of its trace), in their order (split
    between the callback's stages in proportion to the profile's means): the simulation then starts
    from the run's own costs, and what is left of the error is the executor, scheduling and transport
    model's."""
    data = copy.deepcopy(data)
    for proc in data["processes"]:
        for node in proc["nodes"]:
            for cb in node["callbacks"]:
                cpu = costs[f"{node['name']}/{cb['name']}"]["work_cpu_ms"]
                means = [time_model_for(w["ms"]["profile"], w["ms"]["stage"], column="cpu_ms").mean_ms
                         for w in cb["work"]]
                for w, m in zip(cb["work"], means, strict=True):
                    w["ms"] = {"dist": "empirical", "order": "sequence",
                               "samples": [round(float(x) * m / sum(means), 6) for x in cpu]}
    return data


def stats(summary: dict) -> dict:
    e = summary["chains"]["e2e"]
    return {"mean_ms": e["mean_ms"], "p95_ms": e["p95_ms"], "output_hz": summary["output_hz"]}


def cost_ratio(c: dict) -> float:
    """The live run's CPU work over the sampled (profile) work (``c``: its
    :func:`rtsim.live.results.live_work_costs`), all callbacks, every instance but each callback's
    first (whose first calls fill caches and take ten times longer)."""
    return float(sum(v["work_cpu_ms"][1:].sum() for v in c.values()) / sum(v["sampled_ms"][1:].sum() for v in c.values()))


def _mean(runs: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in runs]))


def _err(a: float, b: float) -> str:
    return f"{100 * (a - b) / b:+.1f}%"


def main() -> None:
    t0 = time.monotonic()
    load0 = os.getloadavg()[0]
    cores_all = sorted(os.sched_getaffinity(0))
    rows = []
    jpeg = frame_bytes()
    for detector, config in DETECTORS:
        mid = mid_message_bytes(detector, config)
        for graph, ncores in GRAPHS:
            if ncores > len(cores_all):
                print(f"skip {detector} {graph}: needs {ncores} cores", flush=True)
                continue
            cap = stats(simulate(scenario(scenario_dict(detector, config, graph, ncores, 500.0, mid, jpeg))).summary())["output_hz"]
            for label, frac in (("below", 0.6), ("above", 1.3)):
                data = scenario_dict(detector, config, graph, ncores, round(frac * cap, 1), mid, jpeg)
                sim = stats(simulate(scenario(data)).summary())
                lives, replays, ratios = [], [], []
                for _ in range(REPEATS):
                    with tempfile.TemporaryDirectory() as tmp:
                        run_live(scenario(data), tmp, cores=cores_all[:ncores], nice=NICE)
                        lives.append(stats(live_result(tmp).summary()))
                        costs = live_work_costs(tmp)
                        replays.append(stats(simulate(scenario(replayed(data, costs))).summary()))
                        ratios.append(cost_ratio(costs))
                rows.append({"detector": detector, "config": config, "graph": graph, "cores": ncores, "point": label,
                             "rate_hz": data["sources"][0]["rate_hz"], "frame_bytes": jpeg,
                             "mid_bytes": mid if graph == "chain-mt" else None,
                             "sim": sim, "live": lives, "replayed": replays, "cost_ratio": ratios})
                print(f"{detector} {config} {graph} {ncores}c {label} {data['sources'][0]['rate_hz']} Hz: "
                      f"sim {sim['mean_ms']:.2f} ms, live {[round(v['mean_ms'], 2) for v in lives]}, "
                      f"replayed {[round(v['mean_ms'], 2) for v in replays]}, CPU live/profile "
                      f"{[round(x, 3) for x in ratios]}", flush=True)
    wall = time.monotonic() - t0
    out = {"rows": rows, "wall_s": wall, "load_before": load0, "load_after": os.getloadavg()[0],
           "duration_s": DURATION_S, "warmup_s": WARMUP_S, "repeats": REPEATS, "nice": NICE}
    write_json_atomic(ROOT / "benchmarks" / "results" / "live-real-stages.json", out, indent=1)
    write_report(out, ROOT / "docs" / "live-real-stages.md")
    print("wrote docs/live-real-stages.md and benchmarks/results/live-real-stages.json")


def write_report(out: dict, path: Path) -> None:
    lines = ["# Live with the real detector stages against the simulation", "",
             f"Produced by `python benchmarks/live_real_stages.py` in {out['wall_s'] / 60:.1f} min, load average "
             f"{out['load_before']:.2f} / {out['load_after']:.2f}, live at nice {out['nice']}, "
             f"{out['duration_s']:g} s per run ({out['warmup_s']:g} s warm-up trimmed), {out['repeats']} live runs "
             "per point, at 0.6x (below) and 1.3x (above) the simulated onset. Mono-ST on one core; Mono-MT "
             "(multi-threaded executor, two threads) and Chain-MT as two processes on two cores (beta-VAE: preprocess + encode | score; optical flow: preprocess "
             "+ flow | both encoders + score), the first publishing its stages' outputs (pickled). The live "
             "runs execute the real stages (fresh weights, generated JPEG frames).", "",
             "Two simulations of every point: **from profiles** draws each stage's CPU time from "
             "profiles/x86-dev/DETECTOR-CONFIG-f32.csv (`cpu_ms`), which is what a user predicts before "
             "deploying; **replayed** replays, in order, the CPU time each instance of each callback took in "
             "that live run (`{dist: empirical, order: sequence}`), so its error is the executor, scheduling "
             "and transport model's alone. *CPU live/profile* is the live work's CPU time over the sampled "
             "(profile) time, per run: how far this host's speed was from the profile's during the run.", "",
             "Errors are (sim - live) / live; live = mean of the runs; spread = (max - min) / mean of the runs.", "",
             "| detector | graph | cores | point | rate Hz | live mean ms | spread | from profiles | replayed | "
             "live p95 ms | from profiles | replayed | live out Hz | from profiles | replayed | CPU live/profile |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in out["rows"]:
        lv, sim = r["live"], r["sim"]
        rp = {k: _mean(r["replayed"], k) for k in ("mean_ms", "p95_ms", "output_hz")}
        lm = {k: _mean(lv, k) for k in ("mean_ms", "p95_ms", "output_hz")}
        spread = (max(v["mean_ms"] for v in lv) - min(v["mean_ms"] for v in lv)) / lm["mean_ms"]
        lines.append(
            f"| {r['detector']} {r['config']} | {r['graph']} | {r['cores']} | {r['point']} | {r['rate_hz']:.1f} | "
            f"{lm['mean_ms']:.2f} | {100 * spread:.1f}% | {_err(sim['mean_ms'], lm['mean_ms'])} | "
            f"{_err(rp['mean_ms'], lm['mean_ms'])} | {lm['p95_ms']:.2f} | {_err(sim['p95_ms'], lm['p95_ms'])} | "
            f"{_err(rp['p95_ms'], lm['p95_ms'])} | {lm['output_hz']:.1f} | {_err(sim['output_hz'], lm['output_hz'])} | "
            f"{_err(rp['output_hz'], lm['output_hz'])} | {' / '.join(f'{x:.2f}' for x in r['cost_ratio'])} |")
    with atomic_open(path) as fh:
        fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
