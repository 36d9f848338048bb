"""Trace -> scenario: the graph, the executors and per-callback execution-time models.

:func:`scenario_from_trace` returns a plain mapping that :func:`rtsim.scenario.scenario_from_dict`
accepts. What the trace does not show is assumed and listed, one line each, in the scenario's
``meta.assumed``; a later, richer trace (or the user) can replace it.
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rtsim.errors import InputError
from rtsim.trace.tables import TraceTables

WORK_MODELS = ("empirical", "replay", "lognormal", "gamma", "normal")
#: Topics every rclcpp node has; a callback's publishes to them are not part of the modelled graph.
INFRA_TOPICS = {"/rosout", "/parameter_events"}


def _ms(ns) -> float:
    return round(float(ns) / 1e6, 6)


def work_model(exec_ns: np.ndarray, kind: str) -> dict[str, Any]:
    """A scenario time spec (ms) from measured durations (ns, in the order the instances started):
    resampled (``empirical``), replayed in that order (``replay``) or a fit by moments."""
    ms = np.round(np.asarray(exec_ns, dtype=float) / 1e6, 6)
    if kind == "empirical":
        return {"dist": "empirical", "samples": [float(x) for x in ms]}
    if kind == "replay":
        return {"dist": "empirical", "samples": [float(x) for x in ms], "order": "sequence"}
    mean, std = float(ms.mean()), float(ms.std(ddof=1)) if len(ms) > 1 else 0.0
    if std <= 0 or mean <= 0:
        return {"dist": "constant", "value": round(mean, 6)}
    if kind == "normal":
        return {"dist": "normal", "mean": round(mean, 6), "std": round(std, 6)}
    return {"dist": kind, "mean": round(mean, 6), "std": round(std, 6)}


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_") or "topic"


def scenario_from_trace(tables: TraceTables, *, name: str | None = None, work: str = "empirical",
                        include_internal: bool = False, calibrate: bool = True) -> dict[str, Any]:
    """A scenario mapping from the tables of one trace."""
    if work not in WORK_MODELS:
        raise InputError(f"unknown work model '{work}' (choose from {', '.join(WORK_MODELS)})", field="--work")
    meta = tables.meta
    assumed: list[str] = []
    inst = tables.callbacks
    if inst.empty and tables.callback_defs.empty:
        raise InputError("the trace has no callbacks to model", file=meta.get("source"))
    defs = tables.callback_defs.copy()
    if not include_internal and len(defs):
        internal = defs[defs["internal"].fillna(False).astype(bool)]
        if len(internal):
            n_inst = int(inst["key"].isin(set(internal["key"])).sum())
            assumed.append(f"left out {internal['key'].nunique()} internal callbacks (/parameter_events "
                           f"subscriptions, parameter services; {n_inst} instances in the trace)")
        defs = defs[~defs["internal"].fillna(False).astype(bool)]
    defs = defs[defs["trigger"].isin(["timer", "subscription", "unknown"])]
    defs = defs.drop_duplicates(subset=["process", "key"], keep="first")
    # callbacks seen only as instances (CSV traces, traces started late): add them
    seen = set(zip(defs["process"], defs["key"], strict=False))
    extra = inst[[(p, k) not in seen for p, k in zip(inst["process"], inst["key"], strict=False)]]
    if len(extra) and not include_internal:
        internal_keys = set(tables.callback_defs.loc[tables.callback_defs["internal"].fillna(False).astype(bool), "key"])
        extra = extra[~extra["key"].isin(internal_keys)]
    extra_rows = extra.drop_duplicates(subset=["process", "key"])[["process", "node", "callback", "key", "trigger",
                                                                   "topic"]]
    defs = pd.concat([defs, extra_rows.assign(period_ns=pd.NA)], ignore_index=True) if len(extra_rows) else defs
    if defs.empty:
        raise InputError("the trace has no user callbacks to model (only internal ones)", file=meta.get("source"))

    by_key_inst = {k: g.sort_values("start_ns") for k, g in inst.groupby("key")}
    pubs = tables.publishes
    pub_topics: dict[str, list[str]] = defaultdict(list)
    if len(pubs):
        for (k, topic), _ in pubs.dropna(subset=["key", "topic"]).groupby(["key", "topic"], sort=True):
            if topic not in INFRA_TOPICS:
                pub_topics[k].append(topic)
    procs_meta = meta.get("processes", {}) or {}
    depth_of = {}
    for _, s in tables.subscriptions.iterrows():
        if s["topic"] is not None and pd.notna(s["depth"]):
            depth_of[s["topic"]] = int(s["depth"])

    processes = []
    never_ran, unknown_trigger = [], []
    for proc_name, pdefs in defs.groupby("process", sort=False):
        pmeta = procs_meta.get(proc_name, {})
        nodes = []
        for node_name, ndefs in pdefs.groupby("node", sort=False):
            callbacks = []
            for _, d in ndefs.iterrows():
                key = d["key"]
                runs = by_key_inst.get(key)
                cb: dict[str, Any] = {"name": d["callback"]}
                trigger = d["trigger"]
                if trigger == "unknown":
                    unknown_trigger.append(key)
                    has_topic = runs is not None and runs["topic"].notna().any()
                    trigger = "subscription" if has_topic or isinstance(d["topic"], str) else "timer"
                if trigger == "timer":
                    period = d["period_ns"]
                    if pd.isna(period):
                        if runs is None or len(runs) < 2:
                            raise InputError(f"callback '{key}': no trigger in the trace and too few instances to "
                                             "estimate a period", file=meta.get("source"))
                        period = float(np.median(np.diff(runs["start_ns"].to_numpy(float))))
                        assumed.append(f"{key}: a timer with period {period / 1e6:.3f} ms (median of start-to-start "
                                       "intervals; the trace has no timer_init)")
                    cb["timer_ms"] = _ms(period)
                else:
                    topic = d["topic"] if isinstance(d["topic"], str) else None
                    if topic is None and runs is not None and runs["topic"].notna().any():
                        topic = runs["topic"].dropna().iloc[0]
                    if topic is None:
                        raise InputError(f"callback '{key}': a subscription without a topic", file=meta.get("source"))
                    cb["subscribe"] = topic
                if runs is not None and len(runs):
                    cb["work"] = [{"resource": "cpu", "ms": work_model(runs["exec_ns"].to_numpy(), work)}]
                else:
                    never_ran.append(key)
                    cb["work"] = [{"resource": "cpu", "ms": {"dist": "constant", "value": 0.0}}]
                if pub_topics.get(key):
                    cb["publish"] = [{"topic": t} for t in pub_topics[key]]
                callbacks.append(cb)
            nodes.append({"name": node_name, "callbacks": callbacks})
        processes.append({"name": proc_name, **_runtime_executor(proc_name, pmeta, inst, meta, assumed),
                          "nodes": nodes})
    if never_ran:
        assumed.append(f"no instances (work 0 ms): {', '.join(never_ran)}")
    if unknown_trigger:
        assumed.append(f"trigger inferred from the instances: {', '.join(unknown_trigger)}")
    if work in ("empirical", "replay"):
        assumed.append("execution time = wall time from callback start to end (includes preemption; the trace "
                       "has no CPU time)") if meta.get("format") == "ctf" else None

    # topics, sources and chains
    published = {t for p in processes for n in p["nodes"] for c in n["callbacks"] for t in
                 [x["topic"] for x in c.get("publish", [])]}
    subscribed = {c["subscribe"] for p in processes for n in p["nodes"] for c in n["callbacks"] if "subscribe" in c}
    sources = []
    for topic in sorted(subscribed - published):
        sources.append(_source(topic, tables, assumed))
    # messages published outside any callback (from main, before spinning) start what they feed
    if len(pubs):
        loose = pubs[pubs["instance"].isna() & pubs["topic"].isin(subscribed & published)]
        for topic, g in loose.groupby("topic"):
            span0 = (meta.get("span_ns") or [None])[0] or int(g["time_ns"].min())
            n = len(g)
            dur = max(float(inst["end_ns"].max() - inst["start_ns"].min()) / 1e9 if len(inst) else 1.0, 1e-3)
            rate = n / dur
            start_ms = max(float(g["time_ns"].min() - span0) / 1e6, 0.0)
            sources.append({"name": f"src_{_slug(topic)}_outside", "topic": topic, "rate_hz": round(rate, 6),
                            "jitter_ms": 0.0, "start_ms": round(start_ms, 3)})
            assumed.append(f"{n} messages on {topic} were published outside any callback (from main?); modelled "
                           f"as a source of {rate:.4f} Hz starting at {start_ms:.3f} ms")
    # a callback that publishes in only some of its instances is modelled as publishing in all
    for key, topics_ in pub_topics.items():
        runs = by_key_inst.get(key)
        if runs is None or not len(runs):
            continue
        for t in topics_:
            k = int(((pubs["key"] == key) & (pubs["topic"] == t)).sum())
            if k < len(runs):
                assumed.append(f"{key} published {t} in {k} of {len(runs)} instances; the model publishes in "
                               "every instance")
    topics = {}
    for topic in sorted(subscribed):
        spec = {"history": "keep_last", "depth": depth_of.get(topic, 10), "reliability": "reliable"}
        if topic not in depth_of:
            assumed.append(f"topic {topic}: depth 10 (default QoS; the trace does not show it)")
        topics[topic] = spec
    if topics:
        assumed.append("QoS history keep_last and reliability reliable on every topic (the trace shows depths only)")
    chains = _chains(processes, sources)

    cores = meta.get("cores")
    cpus = meta.get("cpus_seen") or []
    platform_extra, calibrated = calibrate_platform(tables) if calibrate else ({}, [])
    if not cores:
        cores = (max(cpus) + 1) if cpus else 1
        measured = [k for k in ("executor", "transport") if k in platform_extra]
        assumed.append(f"platform: {cores} cores (highest CPU number seen + 1), CPU speed 1.0, no accelerators, "
                       + ("other costs 0" if measured else "message and executor costs 0"))
    span = meta.get("span_ns") or [None, None]
    if len(inst):
        dur_ns = int(inst["end_ns"].max() - inst["start_ns"].min())
    elif span[0] is not None:
        dur_ns = int(span[1] - span[0])
    else:
        dur_ns = 1_000_000_000
    duration_s = max(round(dur_ns * 1.01 / 1e9, 3), 0.001)  # 1% more: the last instance ends inside the run
    host = meta.get("hostname") or "trace-host"
    return {
        "name": name or f"from-trace-{_slug(str(meta.get('scenario') or Path(str(meta.get('source'))).name))}",
        "description": f"built by 'rtsim trace model' from {meta.get('source')} ({meta.get('format')})",
        "platform": {"name": str(host), "cores": int(cores), **platform_extra},
        "run": {"duration_s": duration_s, "warmup_s": 0.0, "seed": 0},
        "sources": sources,
        "processes": processes,
        "topics": topics,
        "chains": chains,
        "meta": {"generated_by": "rtsim trace model", "trace": meta.get("source"), "trace_format": meta.get("format"),
                 "work_model": work, "calibrated": calibrated, "assumed": [a for a in assumed if a]},
    }


def _runtime_executor(proc_name: str, pmeta: dict, inst: pd.DataFrame, meta: dict, assumed: list[str]) -> dict:
    out: dict[str, Any] = {}
    if pmeta.get("runtime"):
        out["runtime"] = pmeta["runtime"]
    else:
        out["runtime"] = "rclcpp"
        if meta.get("format") != "ctf":
            assumed.append(f"process {proc_name}: runtime rclcpp (the trace does not say)")
    ex = pmeta.get("executor")
    if isinstance(ex, dict) and ex.get("kind"):
        kind = ex["kind"]
        out["executor"] = {"kind": kind, **({"threads": int(ex["threads"])} if kind == "multi_threaded"
                                             and ex.get("threads") else {})}
        return out
    threads = sorted({int(t) for t in inst.loc[inst["process"] == proc_name, "thread"].dropna()})
    if len(threads) > 1:
        out["executor"] = {"kind": "multi_threaded", "threads": len(threads)}
        assumed.append(f"process {proc_name}: multi_threaded executor with {len(threads)} threads (callbacks ran "
                       f"on {len(threads)} threads)")
    else:
        out["executor"] = {"kind": "single_threaded"}
        how = "executor tracepoints on one thread" if pmeta.get("executor_traced") else "callbacks ran on one thread"
        assumed.append(f"process {proc_name}: single_threaded executor ({how}; a static single-threaded or events "
                       "executor looks the same)")
    return out


def _source(topic: str, tables: TraceTables, assumed: list[str]) -> dict[str, Any]:
    pubs = tables.publishes
    times = np.sort(pubs.loc[pubs["topic"] == topic, "time_ns"].dropna().to_numpy(float)) if len(pubs) else np.array([])
    how = "publishes in the trace"
    if len(times) < 2:
        inst = tables.callbacks
        times = np.sort(inst.loc[inst["topic"] == topic, "start_ns"].to_numpy(float))
        how = "the subscriber's start times (no publish of it in the trace)"
    if len(times) >= 2:
        gaps = np.diff(times)
        rate = 1e9 / float(np.mean(gaps))
        jitter = float(np.std(gaps)) / 1e6
    else:
        rate, jitter = 1.0, 0.0
        how = "nothing (assumed 1 Hz)"
    assumed.append(f"source for {topic}: {rate:.3f} Hz, jitter {jitter:.3f} ms (from {how}; nothing in the graph "
                   "publishes it)")
    start_ms = 0.0
    return {"name": f"src_{_slug(topic)}", "topic": topic, "rate_hz": round(rate, 6), "jitter_ms": round(jitter, 6),
            "start_ms": start_ms}


def _chains(processes: list[dict], sources: list[dict]) -> list[dict]:
    """From each topic a timer or a source starts, to each sink callback downstream of it."""
    subs_of: dict[str, list[tuple[str, dict]]] = defaultdict(list)
    roots: list[str] = [s["topic"] for s in sources]
    for p in processes:
        for n in p["nodes"]:
            for c in n["callbacks"]:
                key = f"{n['name']}/{c['name']}"
                if "subscribe" in c:
                    subs_of[c["subscribe"]].append((key, c))
                elif c.get("publish"):
                    roots.extend(x["topic"] for x in c["publish"])
    chains, names = [], set()
    for root in dict.fromkeys(roots):
        seen_topics, stack, sinks = {root}, [root], []
        while stack:
            t = stack.pop()
            for key, c in subs_of.get(t, []):
                outs = [x["topic"] for x in c.get("publish", []) if x["topic"] in subs_of]
                if not outs:
                    sinks.append(key)
                for o in outs:
                    if o not in seen_topics:
                        seen_topics.add(o)
                        stack.append(o)
        for sink in dict.fromkeys(sinks):
            name = f"{root}->{sink}"
            if name not in names:
                names.add(name)
                chains.append({"name": name, "from": root, "to": sink})
    return chains


def duration_of(tables: TraceTables) -> float:
    inst = tables.callbacks
    if inst.empty:
        return math.nan
    return float(inst["end_ns"].max() - inst["start_ns"].min()) / 1e9


def calibrate_platform(tables: TraceTables) -> tuple[dict[str, Any], list[str]]:
    """Platform costs the trace measures: executor wake-up and message transport latency.

    - ``executor.wakeup_us``: median of ready -> start over instances whose thread was idle when they
      became ready (its previous instance had ended), with a ready time that is a timer release or a
      message arrival (not a publish time): the delay from an event to the sleeping executor thread
      running the callback.
    - ``transport.inter_process.fixed_us`` / ``intra_process.fixed_us``: median of publish -> arrival
      (CARET's ``on_data_available``) over linked messages between / within processes.
    Returns the platform fields to set and one note per number (also its provenance).
    """
    inst = tables.callbacks
    out: dict[str, Any] = {}
    notes: list[str] = []
    prov: dict[str, dict] = {}
    src = tables.meta.get("source")
    if len(inst) and inst["ready_ns"].notna().any():
        df = inst.sort_values(["pid", "tid", "start_ns"]).copy()
        prev_end = df.groupby(["pid", "tid"], dropna=False)["end_ns"].shift(1)
        # a ready time taken from the publish includes the transport: not a wake-up
        arrival = df["ready_ns"].notna() & (df["ready_source"] != "publish")
        idle = arrival & (prev_end.isna() | (prev_end <= df["ready_ns"]))
        delay = (df.loc[idle, "start_ns"] - df.loc[idle, "ready_ns"]).astype(float)
        delay = delay[delay >= 0]
        if len(delay):
            us = round(float(np.median(delay)) / 1e3, 3)
            out.setdefault("executor", {})["wakeup_us"] = us
            how = f"median ready -> start of {len(delay)} instances on an idle thread, trace {src}"
            prov["executor.wakeup_us"] = {"kind": "measured", "source": how}
            notes.append(f"platform executor.wakeup_us = {us} ({how})")
    links = tables.links
    if len(links) and len(inst):
        ready = inst["ready_ns"].reindex(links["instance"].astype(int)).to_numpy(dtype=float)
        ready_src = inst["ready_source"].reindex(links["instance"].astype(int)).to_numpy()
        pub_pid = tables.publishes.set_index("msg_id")["pid"].reindex(links["msg_id"]).to_numpy(dtype=float)
        sub_pid = inst["pid"].reindex(links["instance"].astype(int)).to_numpy(dtype=float)
        lat = ready - links["publish_ns"].to_numpy(dtype=float)
        arrived = (ready_src == "dds_available") & np.isfinite(lat) & (lat >= 0)
        for kind, same in (("inter_process", False), ("intra_process", True)):
            sel = arrived & ((pub_pid == sub_pid) == same)
            if sel.any():
                us = round(float(np.median(lat[sel])) / 1e3, 3)
                out.setdefault("transport", {})[kind] = {"fixed_us": us}
                how = f"median publish -> arrival of {int(sel.sum())} messages, trace {src}"
                prov[f"transport.{kind}.fixed_us"] = {"kind": "measured", "source": how}
                notes.append(f"platform transport.{kind}.fixed_us = {us} ({how})")
    if prov:
        out["provenance"] = prov
    return out, notes
