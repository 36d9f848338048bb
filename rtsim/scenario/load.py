"""Read a scenario from YAML, apply ``--set`` overrides, validate it whole, before any simulation.

Errors name the file, the field (with list items shown by their name) and the reason, in one line.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from rtsim.errors import InputError, ScenarioError
from rtsim.platform import OVERHEAD_GROUPS, Platform, load_platform, platform_from_dict, scaled_overheads
from rtsim.safe_yaml import copy_data, load_yaml_file, load_yaml_text
from rtsim.scenario.model import ProfileTime, Scenario

# Process fields that ``--set``/``--grid`` may name without a process: they apply to every process.
PROCESS_SHORTHANDS = ("executor", "runtime", "policy", "priority", "affinity", "intra_process")


def parse_override(text: str) -> tuple[str, Any]:
    """``key.path=value`` -> (path, value); the value is read as YAML (numbers, booleans, lists)."""
    if "=" not in text:
        raise ScenarioError(f"override '{text}' is not of the form key.path=value", field="--set")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ScenarioError(f"override '{text}' has an empty key", field="--set")
    try:
        yaml.safe_load(raw)
    except yaml.YAMLError:
        return key, raw  # not YAML: the text itself
    except RecursionError:
        raise ScenarioError(f"value of '{key}' is nested too deeply", field="--set") from None
    try:
        value = load_yaml_text(raw) if raw.strip() else ""
    except InputError as exc:
        raise ScenarioError(f"value of '{key}': {exc.reason}", field="--set") from None
    return key, value


def apply_override(data: dict, key: str, value: Any, *, file: str | Path | None = None) -> dict:
    """Return a copy of the raw scenario mapping with ``key`` (dotted path) set to ``value``."""
    data = copy_data(data)
    parts = key.split(".")
    if parts[0] not in Scenario.model_fields and parts[0] in PROCESS_SHORTHANDS:
        for i in range(len(data.get("processes") or [])):
            data = apply_override(data, ".".join(["processes", str(i), *parts]), value, file=file)
        return data
    if parts[0] == "platform" and len(parts) > 1 and isinstance(data.get("platform"), str):
        data["platform"] = {"base": data["platform"]}
    node: Any = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = ".".join(parts[: depth + 1])
        if isinstance(node, list):
            idx = _list_index(node, part)
            if idx is None:
                raise ScenarioError(f"no item '{part}' in this list", file=file, field=where)
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                if part not in node or node[part] is None:
                    node[part] = {}
                node = node[part]
        else:
            raise ScenarioError("cannot set a field inside a plain value", file=file, field=where)
    return data


def _list_index(items: list, part: str) -> int | None:
    if part.lstrip("-").isdigit():
        idx = int(part)
        return idx if -len(items) <= idx < len(items) else None
    for i, item in enumerate(items):
        if isinstance(item, dict) and item.get("name") == part:
            return i
    return None


def read_yaml(path: str | Path) -> dict:
    """A scenario file's mapping, read safely (:mod:`rtsim.safe_yaml`: sizes, encodings, duplicate
    keys, alias bombs and nesting are checked)."""
    path = Path(path)
    if not path.exists():
        raise ScenarioError("file not found", file=path)
    if path.is_dir():
        raise ScenarioError("is a directory, not a scenario file", file=path)
    try:
        data = load_yaml_file(path)
    except ScenarioError:
        raise
    except InputError as exc:
        raise ScenarioError(exc.reason, file=exc.file, field=exc.field) from None
    if not isinstance(data, dict):
        raise ScenarioError("a scenario must be a YAML mapping", file=path)
    return data


def load_scenario(
    path: str | Path, overrides: list[str] | tuple[str, ...] = (), *, extra: dict[str, Any] | None = None,
    allow: tuple[str, ...] | list[str] = (), warn=None,
) -> Scenario:
    """Read, override and validate a scenario file (``allow``, ``warn``: :func:`check_graph`)."""
    data = read_yaml(path)
    for text in overrides:
        key, value = parse_override(text)
        data = apply_override(data, key, value, file=path)
    for key, value in (extra or {}).items():
        data = apply_override(data, key, value, file=path)
    return scenario_from_dict(data, file=path, base_dir=Path(path).resolve().parent, allow=allow, warn=warn)


def scenario_from_dict(data: dict, *, file: str | Path | None = None, base_dir: Path | None = None,
                       allow: tuple[str, ...] | list[str] = (), warn=None) -> Scenario:
    """Validate a raw mapping (fields, then the graph's cross-references)."""
    data = copy_data(data)
    data["platform"] = _resolve_platform(data.get("platform"), file)
    if "overheads" in data:
        factors = _overhead_factors(data.pop("overheads"), file)
        data["platform"] = _scaled_overheads(data["platform"], factors)
        meta = dict(data.get("meta") or {})
        earlier = meta.get("overheads") if isinstance(meta.get("overheads"), dict) else {}
        # a scenario written out after an earlier scaling: its platform is scaled already, so the
        # record is the product
        meta["overheads"] = {**earlier, **{g: earlier.get(g, 1.0) * f for g, f in factors.items()}}
        data["meta"] = meta
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise ScenarioError(_clean_msg(err["msg"]), file=file, field=_field_path(data, err["loc"])) from None
    check_graph(scenario, file=file, base_dir=base_dir, allow=allow, warn=warn)
    return scenario


def _overhead_factors(raw: Any, file) -> dict[str, float]:
    """``overheads: {GROUP: FACTOR}``: the platform's overhead groups (rtsim.platform.OVERHEAD_GROUPS)
    scaled for this scenario, each factor a number above 0."""
    if not isinstance(raw, dict):
        raise ScenarioError(f"must be a mapping of overhead groups ({', '.join(OVERHEAD_GROUPS)}) to factors",
                            file=file, field="overheads")
    out = {}
    for group, factor in raw.items():
        if group not in OVERHEAD_GROUPS:
            raise ScenarioError(f"unknown overhead group (one of {', '.join(OVERHEAD_GROUPS)})", file=file,
                                field=f"overheads.{group}")
        if isinstance(factor, bool) or not isinstance(factor, int | float) or not 0 < factor < math.inf:
            raise ScenarioError(f"must be a number above 0, got {factor!r}", file=file, field=f"overheads.{group}")
        if not 1e-6 <= factor <= 1e6:
            raise ScenarioError(f"must be within 1e-06 .. 1e+06 (rtsim's limit), got {factor!r}", file=file,
                                field=f"overheads.{group}")
        out[group] = float(factor)
    return out


def _scaled_overheads(plat: Platform, factors: dict[str, float]) -> Platform:
    for group, factor in factors.items():
        plat = scaled_overheads(plat, group, factor)
    return plat


def _resolve_platform(raw: Any, file) -> Platform:
    if raw is None:
        raise ScenarioError("Field required", file=file, field="platform")
    if isinstance(raw, Platform):
        return raw
    if isinstance(raw, str):
        try:
            return load_platform(raw)
        except ScenarioError:
            raise
        except Exception as exc:  # InputError from the catalog: re-attribute to this file
            raise ScenarioError(getattr(exc, "reason", str(exc)), file=file, field="platform") from None
    if isinstance(raw, dict):
        try:
            return platform_from_dict(raw, file=file)
        except Exception as exc:
            reason = getattr(exc, "reason", str(exc))
            raise ScenarioError(reason, file=file, field=getattr(exc, "field", "platform")) from None
    raise ScenarioError("must be a platform name or a mapping", file=file, field="platform")


def _clean_msg(msg: str) -> str:
    return msg.removeprefix("Value error, ")


def _field_path(data: Any, loc: tuple) -> str:
    """pydantic's loc with union-tag parts dropped and list items named: processes[detector].nodes[pre]."""
    out: list[str] = []
    node = data
    for part in loc:
        if isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            item = node[part]
            label = item.get("name") if isinstance(item, dict) and item.get("name") else str(part)
            out[-1:] = [f"{out[-1]}[{label}]"] if out else [f"[{label}]"]
            node = item
        elif isinstance(node, dict) and part in node:
            out.append(str(part))
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and part.isidentifier() and not part[:1].isupper():
            # a missing field (not a union tag such as 'lognormal' or 'ProfileTime')
            if part not in {"constant", "uniform", "normal", "lognormal", "gamma", "weibull",
                            "shifted_exponential", "empirical"}:
                out.append(part)
    return ".".join(out) or "(top level)"


def check_graph(s: Scenario, *, file=None, base_dir: Path | None = None, allow=(), warn=None) -> None:
    """Cross-references the field validators cannot see: names, topics, cores, accelerators; then the
    numbers' ranges and the run's size (:func:`rtsim.scenario.limits.check_limits`) and the graph's
    sense (:func:`rtsim.scenario.limits.check_semantics`: ``allow`` kinds become warnings, passed to
    ``warn``)."""
    from rtsim.scenario.limits import check_limits, check_names, check_semantics

    def fail(field: str, reason: str):
        raise ScenarioError(reason, file=file, field=field)

    seen_proc, seen_node = set(), set()
    for proc in s.processes:
        if proc.name in seen_proc:
            fail(f"processes[{proc.name}].name", f"process name '{proc.name}' is used twice")
        seen_proc.add(proc.name)
        where = f"processes[{proc.name}]"
        if proc.affinity is not None:
            for core in proc.affinity:
                if core >= s.platform.cores:
                    fail(f"{where}.affinity", f"core {core} does not exist (platform has {s.platform.cores} cores: 0-{s.platform.cores - 1})")
        if proc.policy == "fifo" and not 1 <= proc.priority <= s.platform.scheduler.rt_priority_max:
            fail(f"{where}.priority", f"SCHED_FIFO priority must be 1-{s.platform.scheduler.rt_priority_max}, got {proc.priority}")
        if proc.policy == "other" and proc.priority != 0:
            fail(f"{where}.priority", "a priority needs policy: fifo (SCHED_OTHER threads have none)")
        if proc.executor.kind != "multi_threaded" and proc.executor.threads not in (None, 1):
            fail(f"{where}.executor.threads", f"a {proc.executor.kind} executor has one thread")
        for node in proc.nodes:
            if node.name in seen_node:
                fail(f"{where}.nodes[{node.name}].name", f"node name '{node.name}' is used twice")
            seen_node.add(node.name)
            names = [cb.name for cb in node.callbacks]
            for cb in node.callbacks:
                if names.count(cb.name) > 1:
                    fail(f"{where}.nodes[{node.name}].callbacks[{cb.name}].name", "callback name used twice in one node")
                for si, seg in enumerate(cb.work):
                    sw = f"{where}.nodes[{node.name}].callbacks[{cb.name}].work[{si}]"
                    if seg.resource != "cpu" and s.platform.accelerator(seg.resource) is None:
                        have = ", ".join(a.name for a in s.platform.accelerators) or "none"
                        fail(f"{sw}.resource", f"platform '{s.platform.name}' has no accelerator '{seg.resource}' (it has: {have})")
                    if isinstance(seg.ms, ProfileTime):
                        resolve_profile_path(seg.ms.profile, base_dir, file=file, field=f"{sw}.ms.profile")
                        if seg.ms.order == "sequence" and seg.ms.model != "empirical":
                            fail(f"{sw}.ms.order", "order: sequence replays the measured samples: it needs "
                                                   "model: empirical")
    published: dict[str, str] = {}
    for src in s.sources:
        published.setdefault(src.topic, f"source {src.name}")
    for _proc, node, cb in s.callbacks():
        for pub in cb.publish:
            published.setdefault(pub.topic, f"{node.name}/{cb.name}")
    for proc, node, cb in s.callbacks():
        if cb.subscribe is not None and cb.subscribe not in published:
            fail(f"processes[{proc.name}].nodes[{node.name}].callbacks[{cb.name}].subscribe",
                 f"topic '{cb.subscribe}' has no publisher (no source or callback publishes it)")
    keys = {f"{node.name}/{cb.name}" for _, node, cb in s.callbacks()}
    topics_used = set(published) | {cb.subscribe for _, _, cb in s.callbacks() if cb.subscribe}
    for name in s.topics:
        if name not in topics_used:
            fail(f"topics.{name}", f"topic '{name}' is neither published nor subscribed")
    for chain in s.chains:
        for topic in chain.from_topics:
            if topic not in published:
                fail(f"chains[{chain.name}].from", f"unknown topic '{topic}' (published topics: {', '.join(sorted(published))})")
        if chain.end_at == "callback_start" and len(chain.to_keys) > 1:
            fail(f"chains[{chain.name}].end_at", "callback_start needs a chain that ends at one callback")
        if not chain.to_keys:
            fail(f"chains[{chain.name}].to", "names no callback")
        for to in chain.to_keys:
            if to not in keys:
                fail(f"chains[{chain.name}].to", f"unknown callback '{to}' (write node/callback; known: {', '.join(sorted(keys))})")
    if s.run.warmup_s >= s.run.duration_s:
        fail("run.warmup_s", "warm-up must be shorter than the run")
    check_names(s, file=file)
    check_limits(s, file=file)
    check_semantics(s, file=file, allow=allow, warn=warn)


def resolve_profile_path(profile: str, base_dir: Path | None, *, file=None, field="profile") -> Path:
    """A profile path as written, relative to the scenario's folder, or to the project root."""
    from rtsim.platform import CATALOG_DIR

    candidates = [Path(profile)]
    if base_dir is not None:
        candidates.append(base_dir / profile)
    candidates.append(CATALOG_DIR.parent.parent / profile)
    for cand in candidates:
        if cand.exists():
            return cand.resolve()
    raise ScenarioError(f"profile file '{profile}' not found", file=file, field=field)
