"""The paper's design methodology as stages, each keeping its output on disk so a rerun skips it.

    ga        three genetic searches (one per size bucket) over the preprocessing genes; fitness =
              harmonic mean of the AUROCs of the OOD factors; every genome trained once (cache)
    quantize  the winner of each bucket (S, M, L) and the original configuration at f32, f16, qint8
              and int8 (the TPU path): fitness per precision (the paper's Tables I and II)
    profile   each candidate's stages timed on this machine (x86-dev) at f32 and qint8; accelerator
              (Jetson GPU, Edge TPU) encoder times estimated by the roofline model
    simulate  every candidate x platform set-up x callback graph at the camera rate, and the backlog
              onset by a rate sweep
    report    Markdown, JSON and figures (rtsim.design.report)

Output folder layout: ``stages/<stage>.json`` (a stage's result, with the key of its inputs; a key
that differs means the stage runs again), ``profiles/``, ``scenarios/``, ``sweeps/`` (the sweep
store), ``report.md``, ``report.json``, ``figures/``. The genome cache (``cache/genomes.jsonl``
and the trained models under ``cache/models/``) can be shared between output folders.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rtsim.atomic_io import write_json_atomic
from rtsim.design.budget import Budget
from rtsim.design.cache import GenomeCache, genome_cache_key
from rtsim.design.ga import BUCKETS, run_search
from rtsim.design.halfprec import use_emulated_f16
from rtsim.design.progress import Tracker
from rtsim.design.requirements import Requirements
from rtsim.errors import InputError

BUCKET_LABEL = {"small": "S", "medium": "M", "large": "L"}
FACTORS = {"bvae": ("rain", "brightness"), "of": ("rain", "snow")}
#: Table precision -> (precision of the detector code, precision name in rtsim.paper).
PRECISION_NAMES = {"f32": ("f32", "f32"), "f16": ("f16", "f16"), "qint8": ("qint8", "qint8"),
                   "int8": ("qint8", "coral")}
#: rtsim.paper platform set-up -> the table precisions it runs.
SETUP_PRECISIONS = {"jetson-gpu": ("f32", "f16"), "jetson-cpu": ("qint8",), "rpi-cpu": ("f32", "qint8"),
                    "rpi-tpu": ("int8",)}
PROFILE_PLATFORM = "x86-dev"
STAGE_VERSION = 1
#: Bumped when what the simulate stage records changes (3: entry-to-decision of Mono graphs from the
#: callback executions, so a backlogged design still has one).
SIMULATE_VERSION = 5
#: Backlog criteria of the onset sweeps (rtsim.sweep.onset). Looser than the sweep's defaults because a
#: design run simulates short windows: with 20-40 decisions in a window one missing completion is 3-5%
#: of the rate, and one heavy-tailed execution in a third of them looks like growth. A real backlog
#: at KEEP_ALL lowers the output rate below the input and grows the latency by seconds.
ONSET_CRITERIA_ARGS = {"rate_tol": 0.1, "drop_tol": 0.01, "growth_tol": 1.0, "growth_min_ms": 100.0}


@dataclass
class RunStats:
    trained: int = 0          # genomes trained in this run
    reused: int = 0           # genome evaluations answered by the cache
    stages_skipped: list[str] = field(default_factory=list)
    stages_run: list[str] = field(default_factory=list)


@dataclass
class DesignOutcome:
    detector: str
    out_dir: Path
    report: dict
    stats: RunStats
    files: list[Path]

    @property
    def met(self) -> bool:
        return bool(self.report["designs_meeting"])


def _key(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _jsonable(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON: {type(v).__name__}")


def _clean(obj):
    """NaN/inf -> None, numpy scalars -> Python, so stage files are strict JSON."""
    from rtsim.results import clean_json

    return clean_json(obj)


class StageFile:
    """One stage's output: ``{"key": ..., "done": bool, "items": {...}}``; items are saved as they
    finish, so an interrupted stage resumes with the items it had."""

    def __init__(self, path: Path, key: str):
        self.path, self.key = path, key
        self.items: dict[str, Any] = {}
        self.done = False
        self.prior_s = 0.0            # time spent on this stage by earlier, interrupted runs
        self.t0 = time.perf_counter()
        if path.is_file():
            try:
                data = json.loads(path.read_text())
            except json.JSONDecodeError:
                data = {}
            if data.get("key") == key:
                self.items = data.get("items", {})
                self.done = bool(data.get("done"))
                self.prior_s = float(data.get("elapsed_s", 0.0))

    def put(self, name: str, value: Any) -> None:
        self.items[name] = _clean(value)
        self.save()

    def finish(self) -> None:
        self.final_s = self.prior_s + time.perf_counter() - self.t0
        self.done = True
        self.save()

    final_s: float | None = None

    def elapsed_s(self) -> float:
        if self.final_s is not None:
            return self.final_s
        return self.prior_s if self.done else self.prior_s + time.perf_counter() - self.t0

    def save(self) -> None:
        write_json_atomic(self.path, {"key": self.key, "done": self.done, "items": self.items,
                                       "elapsed_s": round(self.elapsed_s(), 2)},
                          indent=1, sort_keys=True, allow_nan=False, default=_jsonable)


def _onset_criteria():
    from rtsim.sweep import BacklogCriteria

    return BacklogCriteria(**ONSET_CRITERIA_ARGS)


class DesignRun:
    """State of one ``rtsim design`` run; :meth:`run` does the stages in order."""

    def __init__(self, detector: str, out_dir: str | Path, budget: Budget, requirements: Requirements, *,
                 cache_path: str | Path | None = None, tracker: Tracker | None = None):
        from detectors.genes import check_detector

        self.detector = check_detector(detector)
        self.budget = budget.check()
        self.req = requirements.check()
        self.out = Path(out_dir)
        if self.out.exists() and not self.out.is_dir():
            raise InputError("the output must be a folder", file=self.out, field="-o")
        self.cache_path = Path(cache_path) if cache_path else self.out / "cache" / "genomes.jsonl"
        self.cache = GenomeCache(self.cache_path)
        self.models_dir = self.cache_path.parent / "models"
        self.data_dir = self.cache_path.parent / "data"
        self.tracker = tracker or Tracker()
        self.stats = RunStats()
        self._bench = None
        self.files: list[Path] = []
        self.stage_files: dict[str, StageFile] = {}

    # -- shared helpers ---------------------------------------------------------------------------

    def bench(self):
        """The generated benchmark, built (or read from the data cache) on first need only."""
        if self._bench is None:
            self.tracker.emit("data", "generating (or loading) the benchmark data")
            self._bench = design_benchmark(self.detector, self.budget, self.data_dir)
        return self._bench

    def _stage(self, name: str, inputs: Any) -> StageFile:
        key = _key({"v": STAGE_VERSION, "stage": name, "detector": self.detector, "inputs": inputs})
        st = StageFile(self.out / "stages" / f"{name}.json", key)
        self.stage_files[name] = st
        return st

    def _torch_threads(self) -> None:
        import torch

        torch.set_num_threads(self.budget.threads)

    # -- stage 1: genetic searches ----------------------------------------------------------------

    def evaluate_genome(self, genes: dict) -> dict:
        """Fitness and AUROCs of a genome at f32; trains it unless the cache has it."""
        from detectors.genes import bucket_of, genes_tag, validate_genes

        genes = validate_genes(self.detector, genes)
        key = genome_cache_key(self.detector, genes, self.budget.train_record())
        hit = self.cache.get(key)
        if hit is not None:
            self.stats.reused += 1
            return hit
        from detectors.model import save_model
        from detectors.training import TrainSettings, evaluate, train_bvae, train_of

        self._torch_threads()
        bench = self.bench()
        settings = TrainSettings(frames_per_run=self.budget.frames_per_run, epochs=self.budget.epochs,
                                 batch_size=self.budget.batch_size, lr=self.budget.lr, seed=self.budget.seed)
        t0 = time.perf_counter()
        if self.detector == "bvae":
            model = train_bvae(genes, bench, settings, precisions=("f32",))
        else:
            model = train_of(genes, bench, settings)
        t1 = time.perf_counter()
        result = evaluate(model, bench, "f32")
        t2 = time.perf_counter()
        tag = genes_tag(self.detector, genes)
        rel = Path("models") / f"{tag}-{key}"
        model.config["precision"] = "f32"
        save_model(model, self.cache_path.parent / rel)
        record = _clean({"key": key, "detector": self.detector, "genes": genes, "tag": tag,
                         "bucket": bucket_of(self.detector, genes), "train": self.budget.train_record(),
                         "auroc": result["auroc"], "fitness": result["fitness"], "model_dir": str(rel),
                         "train_s": round(t1 - t0, 2), "eval_s": round(t2 - t1, 2),
                         "loss_per_epoch": model.config["train"]["loss_per_epoch"]})
        self.cache.put(record)
        self.stats.trained += 1
        return record

    def stage_ga(self) -> dict:
        b = self.budget
        st = self._stage("ga", {"train": b.train_record(), "generations": b.generations, "population": b.population,
                                "mutation": b.mutation, "buckets": list(b.buckets)})
        per_bucket = b.generations * b.population
        self.tracker.plan("ga", per_bucket * len(b.buckets) + 1)
        if st.done:
            self.stats.stages_skipped.append("ga")
            self.tracker.step("ga", "genetic searches: on disk", n=self.tracker.totals["ga"])
            return st.items
        self.stats.stages_run.append("ga")

        def counted(bucket: str):
            def ev(genes: dict) -> dict:
                before = self.stats.trained
                t0 = time.perf_counter()
                rec = self.evaluate_genome(genes)
                cost = time.perf_counter() - t0 if self.stats.trained > before else None
                self.tracker.step("ga", f"{bucket}: {rec['tag']} fitness {rec['fitness']:.3f}"
                                  f"{'' if cost is not None else ' (cache)'}", cost_s=cost)
                return rec
            return ev

        from detectors.genes import PAPER_CONFIGS

        t0 = time.perf_counter()
        orig = self.evaluate_genome(PAPER_CONFIGS[self.detector]["orig"])
        self.tracker.step("ga", f"original {orig['tag']} fitness {orig['fitness']:.3f}",
                          cost_s=time.perf_counter() - t0 if self.stats.trained else None)
        st.items["original"] = _summary(orig)
        for bi, bucket in enumerate(BUCKETS):
            if bucket not in b.buckets:
                continue
            if bucket in st.items:
                self.tracker.step("ga", f"{bucket}: on disk", n=per_bucket)
                continue
            rng = np.random.default_rng([b.seed, bi, 0 if self.detector == "bvae" else 1])
            res = run_search(self.detector, bucket, counted(bucket), population=b.population,
                             generations=b.generations, mutation=b.mutation, rng=rng)
            st.put(bucket, {"evaluations": [{"generation": e.generation, **_summary(e.result)} for e in res.evaluations],
                            "best": _summary(res.best().result),
                            "best_per_generation": res.best_per_generation()})
        st.finish()
        return st.items

    # -- stage 2: quantization --------------------------------------------------------------------

    def candidates(self, ga: dict) -> list[dict]:
        out = [dict(ga[bucket]["best"], name=BUCKET_LABEL[bucket]) for bucket in BUCKETS if bucket in ga]
        out.append(dict(ga["original"], name="orig"))
        return out

    def _load(self, cand: dict):
        from detectors.model import load_model

        return load_model(self.cache_path.parent / cand["model_dir"], self.detector)

    def stage_quantize(self, cands: list[dict]) -> dict:
        st = self._stage("quantize", {"candidates": [c["key"] for c in cands]})
        self.tracker.plan("quantize", 2 * len(cands))
        if st.done:
            self.stats.stages_skipped.append("quantize")
            self.tracker.step("quantize", "quantization: on disk", n=2 * len(cands))
            return st.items
        self.stats.stages_run.append("quantize")
        from detectors.training import calibrate, evaluate

        for cand in cands:
            name = cand["name"]
            row = dict(st.items.get(name, {}))
            row.setdefault("f32", {"auroc": cand["auroc"], "fitness": cand["fitness"]})
            for prec in ("f16", "qint8"):
                if prec in row:
                    self.tracker.step("quantize", f"{name} {prec}: on disk", n=1)
                    continue
                self._torch_threads()
                t0 = time.perf_counter()
                model = self._load(cand)
                bench = self.bench()
                if prec == "qint8":
                    model.calibration["qint8"] = calibrate(model, bench, "qint8")
                if prec == "f16":
                    use_emulated_f16(model)
                res = evaluate(model, bench, prec)
                row[prec] = {"auroc": res["auroc"], "fitness": res["fitness"]}
                if prec == "qint8":
                    row["qint8_calibration"] = model.calibration["qint8"].to_json()
                st.put(name, row)
                self.tracker.step("quantize", f"{name} {prec}: fitness {res['fitness']:.3f}",
                                  cost_s=time.perf_counter() - t0)
            # The TPU path runs a full-integer model; the paper converted one int8 model for both the
            # CPU (qint8) and the Coral columns. Here the qint8 model stands in for it (no Edge TPU
            # compiler on this machine): same weights and activations in int8, same calibration.
            row["int8"] = dict(row["qint8"], note="the qint8 model (one int8 model serves the CPU and the TPU path)")
            st.put(name, row)
        st.finish()
        return st.items

    # -- stage 3: profiles ------------------------------------------------------------------------

    def _frames(self) -> list[bytes]:
        from detectors.data import encode_jpeg, generate_run

        n = self.budget.profile_frames + 10
        return [encode_jpeg(f) for f in generate_run(0, 3, min(n, 200), self.budget.seed)]

    def stage_profile(self, cands: list[dict], quant: dict) -> dict:
        b = self.budget
        st = self._stage("profile", {"candidates": [c["key"] for c in cands], "frames": b.profile_frames,
                                     "threads": b.threads})
        precs = ("f32", "qint8")
        self.tracker.plan("profile", len(cands) * len(precs))
        if st.done:
            self.stats.stages_skipped.append("profile")
            self.tracker.step("profile", "profiles: on disk", n=len(cands) * len(precs))
            return st.items
        self.stats.stages_run.append("profile")
        import platform as pyplatform

        import torch

        from detectors import bvae, optflow
        from detectors.stages import stages_for_model
        from rtsim.profiles import save_profile
        from rtsim.profiles.runner import profile_stages

        frames = None
        for cand in cands:
            for prec in precs:
                item = f"{cand['name']}-{prec}"
                if item in st.items:
                    self.tracker.step("profile", f"{item}: on disk")
                    continue
                frames = frames or self._frames()
                self._torch_threads()
                t0 = time.perf_counter()
                model = self._load(cand)
                if prec == "qint8":
                    cal = quant.get(cand["name"], {}).get("qint8_calibration")
                    cal_cls = bvae.Calibration if self.detector == "bvae" else optflow.Calibration
                    model.calibration["qint8"] = (cal_cls.from_json(cal) if cal
                                                  else model.calibration["f32"])
                stages = stages_for_model(model, prec)
                run = profile_stages(stages, frames, n_frames=b.profile_frames, warmup=5,
                                     gil_probe_frames=max(4, b.profile_frames // 5))
                path = self.out / "profiles" / f"{self.detector}-{cand['name']}-{cand['tag']}-{prec}.csv"
                meta = {"platform": PROFILE_PLATFORM, "method": "measured", "detector": self.detector,
                        "genes": cand["genes"], "precision": prec, "frames": b.profile_frames,
                        "threads": b.threads, "host": pyplatform.node(), "cpu_model": pyplatform.processor(),
                        "torch": torch.__version__, "made_by": "rtsim design",
                        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                        "overhead_ms": run.overhead_ms}
                save_profile(path, meta, run.samples)
                timing = run.samples[run.samples["gil_probe"] == 0]
                st.put(item, {"path": str(path.relative_to(self.out)),
                              "stage_mean_ms": {s: float(g["wall_ms"].mean()) for s, g in timing.groupby("stage")}})
                self.tracker.step("profile", f"{item}: {timing['wall_ms'].sum() / b.profile_frames:.1f} ms/frame "
                                  f"on {PROFILE_PLATFORM}", cost_s=time.perf_counter() - t0)
        st.put("accelerators", self._accelerator_estimates(cands))
        st.finish()
        return st.items

    def _accelerator_estimates(self, cands: list[dict]) -> dict:
        """Roofline estimates (rtsim.platforms.roofline) of one encoder run on the Jetson GPU (f32,
        f16) and the Edge TPU (int8), transfers excluded (the scenario's h2d/d2h bytes add them)."""
        from rtsim.paper import PLATFORMS
        from rtsim.platform import load_platform
        from rtsim.platforms.roofline import count_model, estimate_ms

        out = {}
        for cand in cands:
            model = self._load(cand)
            shape = model.input_shape()
            enc = next(iter(model.encoders.values()))   # OF: the two encoders are the same network
            row = {}
            for setup, prec, nbytes in (("jetson-gpu", "f32", 4), ("jetson-gpu", "f16", 2), ("rpi-tpu", "int8", 1)):
                plat = load_platform(PLATFORMS[setup].catalog)
                acc = plat.accelerator(PLATFORMS[setup].accel)
                est = estimate_ms(count_model(enc, shape, nbytes), acc)
                row[f"{setup}/{prec}"] = {"ms": est["layers_ms"] + est["launch_ms"] + est["weight_stream_ms"],
                                          "parts": est, "platform": plat.name}
            out[cand["name"]] = row
        return out

    # -- stage 4: simulation ----------------------------------------------------------------------

    def design_points(self, cands: list[dict]) -> list[tuple[dict, str, str, str]]:
        pts = []
        for cand in cands:
            for setup in self.budget.platforms:
                for prec in SETUP_PRECISIONS[setup]:
                    for graph in self.budget.graphs:
                        pts.append((cand, setup, prec, graph))
        return pts

    def scenario_for(self, cand: dict, setup: str, prec: str, graph: str, profiles: dict) -> dict:
        """The paper's scenario (rtsim.paper) for this point, with the candidate's own geometry and
        its measured profiles (CPU stages) or roofline estimates (accelerator encoders)."""
        from rtsim.paper import PROFILE_STAGES, build_paper_scenario

        _, paper_prec = PRECISION_NAMES[prec]
        label = cand["name"]
        data = build_paper_scenario(self.detector, label, paper_prec, graph, setup, "keep-all", times="profile")
        cpu_prec = "f32" if prec in ("f32", "f16") else "qint8"
        prof_path = str((self.out / profiles[f"{label}-{cpu_prec}"]["path"]).resolve())
        acc = profiles["accelerators"][label].get(f"{setup}/{prec}")
        geom = _geometry(self.detector, cand["genes"])
        bpe = {"f32": 4, "f16": 2, "qint8": 1, "int8": 1}[prec]
        for proc in data["processes"]:
            for node in proc["nodes"]:
                for cb in node["callbacks"]:
                    for seg in cb["work"]:
                        if seg.get("name") not in PROFILE_STAGES[self.detector]:
                            continue
                        if seg["resource"] == "cpu":
                            seg["ms"] = {"profile": prof_path, "stage": seg["name"]}
                            seg["measured_on"] = PROFILE_PLATFORM
                        else:
                            ms = float(acc["ms"])
                            seg["ms"] = {"dist": "lognormal", "mean": ms, "std": max(0.05 * ms, 1e-3)}
                            seg["measured_on"] = acc["platform"]
                            seg["h2d_bytes"] = int(geom["elements"] * bpe)
                            seg["d2h_bytes"] = int(geom["outputs"] * bpe)
                    for pub in cb.get("publish", []):
                        if pub["topic"] in ("/of/flow_h", "/of/flow_v"):
                            pub["bytes"] = int(geom["elements"] * 8)
        data["name"] = f"design/{self.detector}/{setup}/{label}-{cand['tag']}-{prec}-{graph}"
        data["description"] = (f"rtsim design: {cand['tag']} ({label}) {prec} as {graph} on {setup}; detector "
                               f"stages from profiles measured on {PROFILE_PLATFORM}, accelerator encoders "
                               "from the roofline estimate")
        data["run"]["duration_s"] = float(self.budget.sim_duration_s)
        data["sources"][0]["rate_hz"] = float(self.budget.camera_hz)
        data["meta"].update({"generator": "rtsim.design", "genes": cand["genes"], "tag": cand["tag"],
                             "times": "profile+roofline"})
        return data

    def stage_simulate(self, cands: list[dict], profiles: dict) -> dict:
        b = self.budget
        st = self._stage("simulate", {"v": SIMULATE_VERSION, "candidates": [c["key"] for c in cands], "profiles": profiles,
                                      "platforms": list(b.platforms), "graphs": list(b.graphs),
                                      "duration": b.sim_duration_s, "camera_hz": b.camera_hz, "onset": b.onset,
                                      "rates": list(b.onset_rates), "tol": b.onset_tol_hz})
        pts = self.design_points(cands)
        self._profiles = profiles
        self.tracker.plan("simulate", len(pts))
        if st.done:
            self.stats.stages_skipped.append("simulate")
            self.tracker.step("simulate", "simulations: on disk", n=len(pts))
            return st.items
        self.stats.stages_run.append("simulate")
        from rtsim.engine import simulate
        from rtsim.paper import dump_yaml
        from rtsim.scenario.load import scenario_from_dict

        for cand, setup, prec, graph in pts:
            item = f"{cand['name']}/{setup}/{prec}/{graph}"
            if item in st.items:
                self.tracker.step("simulate", f"{item}: on disk")
                continue
            t0 = time.perf_counter()
            data = self.scenario_for(cand, setup, prec, graph, profiles)
            path = self.out / "scenarios" / setup / f"{cand['name']}-{prec}-{graph}.yaml"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(dump_yaml(data, "design", "rtsim.design"))
            scenario = scenario_from_dict(data, file=path, base_dir=path.parent)
            res = simulate(scenario, base_dir=path.parent)
            row = _timing(res, data)
            row["scenario"] = str(path.relative_to(self.out))
            if b.onset:
                row.update(self._onset(path, setup))
            else:
                row["sustained_hz"] = row["output_hz"]
            st.put(item, row)
            self.tracker.step("simulate", f"{item}: e2e p99 {_ms(row['e2e_p99_ms'])}, sustains "
                              f"{row['sustained_hz']:.1f} fps", cost_s=time.perf_counter() - t0)
        st.put("compare", self._compare_at_sustained_rate(pts, st.items))
        st.finish()
        return st.items

    def _compare_at_sustained_rate(self, pts, items: dict) -> dict:
        """The comparison designs (rpi-cpu, mono-st) simulated again at a rate all of them sustain
        (80% of the lowest sustained rate, at least 0.5 fps), so that the end-to-end latency is
        compared without a backlog: at the camera rate the original may never catch up."""
        from rtsim.engine import simulate
        from rtsim.scenario.load import scenario_from_dict

        comp = [(c, s, p, g) for c, s, p, g in pts if s == "rpi-cpu" and g == "mono-st"]
        sustained = [items[f"{c['name']}/{s}/{p}/{g}"]["sustained_hz"] for c, s, p, g in comp]
        rate = round(max(0.5, 0.8 * min(sustained)), 3) if sustained else self.budget.camera_hz
        duration = min(120.0, max(self.budget.sim_duration_s, 2.0 + 30.0 / rate))
        out = {"rate_hz": rate, "duration_s": duration, "designs": {}}
        for cand, setup, prec, graph in comp:
            item = f"{cand['name']}/{setup}/{prec}/{graph}"
            path = self.out / items[item]["scenario"]
            data = self.scenario_for(cand, setup, prec, graph, self._profiles)
            data["sources"][0]["rate_hz"] = rate
            data["run"]["duration_s"] = duration
            res = simulate(scenario_from_dict(data, file=path, base_dir=path.parent), base_dir=path.parent)
            out["designs"][item] = _timing(res, data)
            self.tracker.emit("simulate", f"{item} at {rate:g} fps: e2e mean {_ms(out['designs'][item]['e2e_mean_ms'])}")
        return out

    def _onset(self, path: Path, setup: str) -> dict:
        from rtsim.sweep import ResultStore, SerialRunner, make_plan, run_sweep

        plan = make_plan(path, rates=list(self.budget.onset_rates), duration_s=self.budget.sim_duration_s,
                         onset_tol_hz=self.budget.onset_tol_hz, criteria=_onset_criteria())
        store = ResultStore(self.out / "sweeps" / f"{setup}.csv")
        outcome = run_sweep(plan, store, SerialRunner())
        o = outcome.onsets[0]
        top = max(self.budget.onset_rates)
        if o["status"] == "not_reached":
            sustained = top
        elif o["status"] == "below_range":
            sustained = 0.0
        else:
            sustained = float(o["lo_hz"])
        return {"backlog_onset_hz": o["backlog_onset_hz"], "onset_status": o["status"], "onset_lo_hz": o["lo_hz"],
                "onset_hi_hz": o["hi_hz"], "sustained_hz": sustained,
                "onset_points": len(outcome.points), "onset_computed": outcome.computed}

    # -- all of it --------------------------------------------------------------------------------

    def run(self) -> DesignOutcome:
        from rtsim.design.report import build_report, write_report

        t0 = time.perf_counter()
        ga = self.stage_ga()
        cands = self.candidates(ga)
        quant = self.stage_quantize(cands)
        profiles = self.stage_profile(cands, quant)
        sims = self.stage_simulate(cands, profiles)
        self.tracker.plan("report", 1)
        report = build_report(self.detector, self.budget, self.req, ga, cands, quant, profiles, sims,
                              elapsed_s=time.perf_counter() - t0, stats=self.stats,
                              stage_s={k: v.elapsed_s() for k, v in self.stage_files.items()},
                              cache_records=self.cache.records())
        files = write_report(report, self.out)
        self.tracker.step("report", f"report written to {self.out / 'report.md'}", cost_s=0.0)
        self.files = files
        return DesignOutcome(self.detector, self.out, report, self.stats, files)


def design_benchmark(detector: str, budget: Budget, data_dir: Path):
    """detectors.datasets' benchmark for the budget, kept as a pickle in ``data_dir``; with fewer
    scenes than all (tiny budgets), the first ``budget.scenes`` scenes only."""
    from detectors.data import N_SCENES
    from detectors.datasets import CACHE_VERSION, build_benchmark, cached_benchmark

    if budget.scenes == N_SCENES:
        return _cut(cached_benchmark(detector, budget.frames_per_run, budget.seed, data_dir), budget)
    import pickle

    path = data_dir / f"bench-{CACHE_VERSION}-{detector}-{budget.frames_per_run}-{budget.seed}-s{budget.scenes}.pkl"
    if path.is_file():
        with path.open("rb") as fh:
            return _cut(pickle.load(fh), budget)
    bench = build_benchmark(detector, budget.frames_per_run, budget.seed, scenes=tuple(range(budget.scenes)))
    data_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    with tmp.open("wb") as fh:
        pickle.dump(bench, fh, protocol=pickle.HIGHEST_PROTOCOL)
    tmp.replace(path)
    return _cut(bench, budget)


def _cut(bench, budget: Budget):
    """The budget's cuts: at most ``max_train_frames`` training frames (each run's training segment
    cut to its share, consecutive frames kept for the optical flow), episodes cut to
    ``episode_frames`` (in-distribution and OOD episodes alike, so the test set stays 1:1)."""
    from dataclasses import replace

    train = bench.train
    if budget.max_train_frames is not None:
        share = max(4, -(-budget.max_train_frames // len(train)))
        train = [seg[:share] for seg in train]
    n = budget.episode_frames

    def cut(episodes):
        return {f: [replace(e, frames=e.frames[:n]) for e in eps] for f, eps in episodes.items()}

    if n is None:
        return replace(bench, train=train)
    return replace(bench, train=train, test=cut(bench.test), validation=cut(bench.validation))


def _ms(v) -> str:
    return "n/a (no decision in the window)" if v is None else f"{v:.1f} ms"


def _summary(rec: dict) -> dict:
    return {k: rec[k] for k in ("key", "genes", "tag", "bucket", "auroc", "fitness", "model_dir", "train_s")
            if k in rec}


def _geometry(detector: str, genes: dict) -> dict:
    """Elements of one encoder input, and of its output (mu and variance or logvar)."""
    if detector == "bvae":
        ch = 1 if genes["color"] == "gray" else 3
        return {"elements": genes["size"] ** 2 * ch, "outputs": 2 * 36}
    from detectors.genes import of_hw

    h, w = of_hw(genes["size"])
    return {"elements": h * w * genes["depth"], "outputs": 2 * 12}


def _timing(res, data: dict) -> dict:
    """Callback-entry-to-decision time (the paper's response time) and the end-to-end latency from
    the camera publish.

    Entry to decision: for Mono graphs, the detector callback's executions that started in the
    measured window, entry to end: what a clock read at the callback's entry measured in the paper,
    whether or not frames queue before it. For Chain-MT, per chain instance from the entry of the
    first callback that took the frame to the decision (SimResult.chain_entry_to_decision_ms), waits
    between the chain's callbacks included; None when no instance completed in the window.
    End-to-end: chain instances published in the window; None when none completed (backlogged)."""
    summ = res.summary()
    chain = summ["chains"]["e2e"]
    if data["meta"]["graph"] in ("mono-st", "mono-mt"):
        ends = data["chains"][0]["to"]
        ends = ends if isinstance(ends, list) else [ends]
        cbs = res.measured_callbacks()
        entry = cbs.loc[cbs["key"].isin(ends), "exec_ns"].to_numpy() / 1e6
        source = "callback executions in the window"
    else:
        entry = res.chain_entry_to_decision_ms("e2e")
        source = "chain instances in the window"
    return {"in_callback_mean_ms": float(entry.mean()) if len(entry) else None,
            "in_callback_p99_ms": float(np.percentile(entry, 99)) if len(entry) else None,
            "in_callback_count": int(len(entry)), "in_callback_source": source,
            "e2e_mean_ms": chain["mean_ms"], "e2e_p50_ms": chain["p50_ms"], "e2e_p95_ms": chain["p95_ms"],
            "e2e_p99_ms": chain["p99_ms"], "e2e_max_ms": chain["max_ms"], "e2e_count": chain["count"],
            "dropped": chain["dropped"], "input_hz": summ["input_hz"], "output_hz": summ["output_hz"]}


def run_design(detector: str, out_dir: str | Path, budget: Budget, requirements: Requirements, *,
               cache_path: str | Path | None = None, tracker: Tracker | None = None) -> DesignOutcome:
    """The whole methodology for one detector; see the module docstring."""
    return DesignRun(detector, out_dir, budget, requirements, cache_path=cache_path, tracker=tracker).run()
