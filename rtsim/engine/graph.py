"""The callback graph of a scenario: processes, nodes' callbacks, groups, topics and chains, with
every execution time resolved to a scaled time model. No run state: the SimPy environment, the
scheduler and the records belong to the run (:mod:`rtsim.engine.runtime`).

:func:`resolve_time_models` runs first, before any simulation object exists: it turns every
profile reference into a time model (each profile and each platform of ``measured_on`` loaded once)
and scales it to the scenario's platform, so that a bad reference fails before anything runs.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rtsim import timemodels
from rtsim.engine.topics import SubscriptionBuffer
from rtsim.errors import InputError, ScenarioError
from rtsim.platform import Platform, load_platform
from rtsim.scenario.model import Node, Process, ProfileTime, Scenario, Segment

NS_PER_MS = 1_000_000

KIND_RANK = {
    # rclcpp Executor::get_next_ready_executable: timers, subscriptions, services, clients, waitables
    "single_threaded": {"timer": 0, "subscription": 1, "waitable": 4},
    "multi_threaded": {"timer": 0, "subscription": 1, "waitable": 4},
    # StaticSingleThreadedExecutor::execute_ready_executables: subscriptions, timers, ..., waitables
    "static_single_threaded": {"subscription": 0, "timer": 1, "waitable": 4},
    "events": {"timer": 0, "subscription": 1, "waitable": 4},
}


def ms_to_ns(ms: float) -> int:
    return int(round(ms * NS_PER_MS))


def stream_rng(seed: int, *names: str) -> np.random.Generator:
    """An independent random stream per named model, stable when the graph changes elsewhere."""
    key = [zlib.crc32("/".join(names).encode())]
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


# -- time models ------------------------------------------------------------------------------------

def resolve_time_models(scenario: Scenario, base_dir: Path | None) -> dict[tuple[str, int], timemodels.TimeModel]:
    """``(callback key, segment index) -> time model`` on the scenario's platform, for every segment."""
    from rtsim.profiles.models import cached_profile, time_model_for
    from rtsim.scenario.load import resolve_profile_path

    platform = scenario.platform
    platforms: dict[str, Platform] = {}
    out = {}
    for _proc, node, cb in scenario.callbacks():
        key = f"{node.name}/{cb.name}"
        for index, seg in enumerate(cb.work):
            spec = seg.ms
            where = f"{key}.work[{index}]"
            measured_on = seg.measured_on
            if isinstance(spec, ProfileTime):
                path = resolve_profile_path(spec.profile, base_dir, field=f"{where}.ms.profile")
                model = time_model_for(path, spec.stage, model=spec.model, column=spec.column, order=spec.order)
                if measured_on is None:
                    measured_on = cached_profile(path).metadata.get("platform")
            else:
                model = timemodels.REGISTRY[spec.dist](**spec.model_dump(exclude={"dist"}))
            out[(key, index)] = _scaled(model, seg, measured_on, platform, platforms, where)
    return out


def _scaled(model, seg: Segment, measured_on: str | None, platform: Platform, platforms: dict, where: str):
    if measured_on is not None and measured_on != platform.name:
        if measured_on not in platforms:
            try:
                platforms[measured_on] = load_platform(measured_on)
            except InputError as exc:
                raise ScenarioError(exc.reason, field=f"{where}.measured_on") from None
        ref = platforms[measured_on]
        if seg.resource == "cpu":
            factor = platform.cpu_scale_from(ref)
        else:
            mine, theirs = platform.accelerator(seg.resource), ref.accelerator(seg.resource)
            factor = (theirs.speed if theirs else 1.0) / mine.speed
        return model.scaled(factor) if factor != 1.0 else model
    if seg.resource != "cpu":
        return model.scaled(1.0 / platform.accelerator(seg.resource).speed)
    return model


# -- the graph ------------------------------------------------------------------------------------

@dataclass(eq=False)
class SegmentRt:
    resource: str  # "cpu" or an accelerator name
    model: timemodels.TimeModel
    rng: np.random.Generator
    gil: bool
    h2d_bytes: int
    d2h_bytes: int
    slowdown: float
    #: an accelerator segment's (device, launch ns, transfer ns), set on its first run (runtime)
    accel: tuple | None = None

    def sample_ns(self) -> int:
        return int(round(self.model.sample(self.rng) * self.slowdown * NS_PER_MS))


@dataclass(eq=False)
class GroupRt:
    name: str
    exclusive: bool
    index: int
    taken: bool = False
    active: int = 0


@dataclass(eq=False)
class CallbackRt:
    key: str
    name: str
    node: str
    process: ProcessRt
    group: GroupRt
    kind: str  # "timer" | "subscription" | "waitable"
    reg_index: int
    node_index: int
    segments: list[SegmentRt]
    publishes: list[tuple[str, int, str]]  # (topic, bytes, payload)
    topic: str | None = None
    buffer: SubscriptionBuffer | None = None
    period_ns: int = 0
    next_call_ns: int = 0
    in_flight: bool = False
    #: what the run needs of it that never changes (rtsim.engine.instance.CallbackPlan)
    plan: object = None

    @property
    def trigger(self) -> str:
        return "timer" if self.kind == "timer" else "subscription"

    def is_ready(self, now: int) -> bool:
        if self.kind == "timer":
            return now >= self.next_call_ns
        return bool(self.buffer.queue)

    def call_timer(self, now: int) -> int:
        """rcl_timer_call: the next call moves one period; missed periods are skipped. Returns the
        release time this call serves."""
        release = self.next_call_ns
        nxt = release + self.period_ns
        if nxt < now:
            ahead = now - nxt
            nxt += (1 + (ahead - 1) // self.period_ns) * self.period_ns
        self.next_call_ns = nxt
        return release


@dataclass(eq=False)
class ProcessRt:
    spec: Process
    index: int
    gil: object = None  # the interpreter lock (rtsim.engine.gil.Gil) of an rclpy process
    callbacks: list[CallbackRt] = field(default_factory=list)
    threads: list = field(default_factory=list)
    executor: object = None
    #: the middleware receive thread and its inbox (rtsim.engine.middleware)
    receiver: object = None
    inbox: object = None
    #: the spec's name, and whether it runs rclpy (fixed for the run)
    name: str = field(init=False)
    rclpy: bool = field(init=False)

    def __post_init__(self):
        self.name = self.spec.name
        self.rclpy = self.spec.runtime == "rclpy"


DONE, LOST = 1, 2  # ChainRt.flags bits


@dataclass(eq=False)
class ChainRt:
    name: str
    from_topics: tuple[str, ...]
    to_keys: tuple[str, ...]
    start_at: str = "publish"  # or "callback_start": a sample's time is its publishing callback's start
    end_at: str = "callback_end"  # or "callback_start"
    #: one byte per message id: whether a source sample of that id is part of a completed instance
    #: (DONE) or lost its message to a full buffer or an overwritten join input somewhere (LOST); a
    #: byte per message keeps a day's run small
    flags: bytearray = field(default_factory=bytearray)
    #: origin -> the end callbacks that have processed it so far (chains that end at several)
    partial: dict = field(default_factory=dict)
    #: several sources: the instances (tuples of their samples) that completed
    done_instances: set = field(default_factory=set)

    @property
    def from_topic(self) -> str:
        return self.from_topics[0]

    def instance(self, origins: dict) -> tuple | None:
        """(instance, msg_id, start_ns) of the instance a message with ``origins`` belongs to, or None.
        One source: the instance is its origin ``(msg_id, publish_ns, callback start ns)``. Several
        sources: the instance is the tuple of their samples, it starts at the latest."""
        at = 2 if self.start_at == "callback_start" else 1
        if len(self.from_topics) == 1:
            o = origins.get(self.from_topics[0])
            return None if o is None else (o, o[0], o[at])
        samples = tuple(origins.get(t) for t in self.from_topics)
        if any(o is None for o in samples):
            return None
        latest = max(samples, key=lambda o: o[at])
        return samples, latest[0], latest[at]

    def _flag(self, msg_id: int, bit: int) -> None:
        flags = self.flags
        if msg_id >= len(flags):
            flags.extend(bytes(max(msg_id + 1 - len(flags), 65536)))
        flags[msg_id] |= bit

    def completes(self, instance, key: str) -> bool:
        """Record that ``key`` processed ``instance``; True when that completes it."""
        several = len(self.from_topics) > 1
        if several:
            if instance in self.done_instances:
                return False
        else:
            msg_id = instance[0]
            if msg_id < len(self.flags) and self.flags[msg_id] & DONE:
                return False
        if len(self.to_keys) > 1:
            seen = self.partial.setdefault(instance, set())
            seen.add(key)
            if len(seen) < len(self.to_keys):
                return False
            del self.partial[instance]
        if several:
            self.done_instances.add(instance)
            for o in instance:
                self._flag(o[0], DONE)
        else:
            self._flag(instance[0], DONE)
        return True

    def mark_lost(self, origins: dict) -> None:
        """A message carrying ``origins`` was dropped or overwritten: its source samples are lost."""
        for topic in self.from_topics:
            o = origins.get(topic)
            if o is not None:
                self._flag(o[0], LOST)

    def lost_count(self, first_id: int) -> int:
        """Source samples from message id ``first_id`` on that lost a message and are part of no
        completed instance."""
        return self.flags[first_id:].count(LOST)


@dataclass
class Graph:
    processes: list[ProcessRt]
    subs_by_topic: dict[str, list[CallbackRt]]
    chains: list[ChainRt]
    chain_topics: set[str]
    chains_by_key: dict[str, list[ChainRt]]
    chains_at_start: dict[str, list[ChainRt]]


def build_graph(scenario: Scenario, seed: int, models: dict, slowdown: float) -> Graph:
    """The runtime graph of ``scenario`` with the resolved ``models`` (:func:`resolve_time_models`);
    ``slowdown``: the memory-pressure factor on CPU work."""
    intra_publishers: dict[str, set[str]] = {}
    for proc, _node, cb in scenario.callbacks():
        for pub in cb.publish:
            intra_publishers.setdefault(pub.topic, set()).add(proc.name)
    subs_by_topic: dict[str, list[CallbackRt]] = {}
    processes = []
    reg = group_index = node_index = 0
    for pi, spec in enumerate(scenario.processes):
        proc = ProcessRt(spec, pi)
        for node in spec.nodes:
            default = GroupRt(f"{node.name}/default", True, group_index)
            group_index += 1
            groups = {}
            for gname, gkind in node.groups.items():
                groups[gname] = GroupRt(f"{node.name}/{gname}", gkind == "mutually_exclusive", group_index)
                group_index += 1
            for cb in node.callbacks:
                group = groups[cb.group] if cb.group else default
                rt = _callback(scenario, seed, models, slowdown, proc, node, cb, group, reg, node_index,
                               intra_publishers)
                proc.callbacks.append(rt)
                if rt.topic is not None:
                    subs_by_topic.setdefault(rt.topic, []).append(rt)
                reg += 1
            node_index += 1
        processes.append(proc)
    chains = [ChainRt(c.name, c.from_topics, c.to_keys, c.start_at, c.end_at) for c in scenario.chains]
    chains_by_key: dict[str, list[ChainRt]] = {}  # chains that end when these callbacks end
    chains_at_start: dict[str, list[ChainRt]] = {}  # ... when these callbacks start
    for ch in chains:
        for key in ch.to_keys:
            ends = chains_at_start if ch.end_at == "callback_start" else chains_by_key
            ends.setdefault(key, []).append(ch)
    return Graph(processes, subs_by_topic, chains, {t for c in chains for t in c.from_topics}, chains_by_key,
                 chains_at_start)


def _callback(scenario: Scenario, seed: int, models: dict, slowdown: float, proc: ProcessRt, node: Node, cb,
              group: GroupRt, reg: int, node_index: int, intra_publishers: dict[str, set[str]]) -> CallbackRt:
    key = f"{node.name}/{cb.name}"
    segments = []
    for i, seg in enumerate(cb.work):
        resource = seg.resource if seg.resource == "cpu" else scenario.platform.accelerator(seg.resource).name
        gil = seg.gil if seg.gil is not None else proc.rclpy
        segments.append(SegmentRt(resource, models[(key, i)], stream_rng(seed, key, str(i)), gil and proc.rclpy,
                                  seg.h2d_bytes, seg.d2h_bytes, slowdown if resource == "cpu" else 1.0))
    publishes = []
    for pub in cb.publish:
        nbytes = pub.bytes if pub.bytes is not None else (scenario.topic(pub.topic).bytes or 0)
        publishes.append((pub.topic, nbytes, pub.payload))
    if cb.timer_ms is not None:
        period = ms_to_ns(cb.timer_ms)
        return CallbackRt(key, cb.name, node.name, proc, group, "timer", reg, node_index, segments, publishes,
                          period_ns=period, next_call_ns=period)
    qos = scenario.topic(cb.subscribe)
    history, depth = qos.history, qos.depth
    if cb.qos is not None:
        history = cb.qos.history or history
        depth = cb.qos.depth or depth
    buf = SubscriptionBuffer(key, cb.subscribe, history == "keep_all", depth)
    intra = proc.spec.intra_process and proc.name in intra_publishers.get(cb.subscribe, set())
    return CallbackRt(key, cb.name, node.name, proc, group, "waitable" if intra else "subscription", reg,
                      node_index, segments, publishes, topic=cb.subscribe, buffer=buf)
