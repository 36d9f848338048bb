"""A live run's own trace against the ros2_tracing trace recorded beside it (``--ros2-tracing``).

The runner stamps its events itself (``time.monotonic_ns()`` in the callback's thread): a ``publish``
just before ``Publisher.publish``, a ``take`` on entering the subscription callback. ros2_tracing
stamps the same moments inside rcl and rmw on the same clock (LTTng's monotonic clock; the CTF
metadata gives its offset from the epoch, which babeltrace2 adds and this removes). So every runner
publish must have an ``rcl_publish`` on the same thread shortly after it, and every runner take an
``rmw_take`` (``taken = 1``) on the same thread shortly before it. :func:`agreement` pairs them and
reports, per process and topic, the counts on both sides, how many paired, and the offsets.
"""

from __future__ import annotations

import bisect
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

from rtsim.trace.ctf import find_ctf_traces, read_ctf
from rtsim.trace.live_format import read_live

#: a runner event and its tracepoint further apart than this are not the same moment
PAIR_WINDOW_NS = 5_000_000
INTERNAL_TOPICS = {"/parameter_events", "/rosout"}


def clock_offset_ns(ctf_dir: Path) -> int:
    """The epoch offset babeltrace2 adds to LTTng's monotonic clock (from the first trace's metadata)."""
    text = (find_ctf_traces(ctf_dir)[0] / "metadata").read_text(errors="replace")
    m = re.search(r"clock\s*\{([^}]*)\}", text)
    if not m:
        raise ValueError(f"{ctf_dir}: no clock in the CTF metadata")
    body = m.group(1)

    def field(name: str, default: int) -> int:
        f = re.search(rf"\b{name}\s*=\s*(-?\d+)", body)
        return int(f.group(1)) if f else default

    freq = field("freq", 1_000_000_000)
    return field("offset_s", 0) * 1_000_000_000 + field("offset", 0) * 1_000_000_000 // freq


def _tracepoints(ctf_dir: Path) -> tuple[dict, dict]:
    """(publishes, takes, topic of each handle): tracepoint times by (pid, tid), on the monotonic clock."""
    events, _report = read_ctf(ctf_dir)
    offset = clock_offset_ns(ctf_dir)
    pub_topic, sub_topic = {}, {}
    pubs, takes = defaultdict(list), defaultdict(list)
    for ev in events:
        f = ev.fields
        if ev.name == "ros2:rcl_publisher_init":
            pub_topic[(ev.pid, f["publisher_handle"])] = f["topic_name"]
        elif ev.name == "ros2:rcl_subscription_init":
            sub_topic[(ev.pid, f["rmw_subscription_handle"])] = f["topic_name"]
        elif ev.name == "ros2:rcl_publish":
            topic = pub_topic.get((ev.pid, f["publisher_handle"]))
            if topic not in INTERNAL_TOPICS:
                pubs[(ev.pid, ev.tid)].append((ev.time_ns - offset, topic))
        elif ev.name == "ros2:rmw_take" and f.get("taken"):
            topic = sub_topic.get((ev.pid, f["rmw_subscription_handle"]))
            if topic is not None:  # rmw's own discovery subscription has no rcl subscription
                takes[(ev.pid, ev.tid)].append((ev.time_ns - offset, topic))
    return pubs, takes


def _pair(runner: list[tuple[int, str]], points: list[tuple[int, str]], after: bool) -> tuple[list[int], int]:
    """Offsets (ns, tracepoint minus runner) of runner events paired one to one with the nearest
    tracepoint of the same topic after (``after``) or before them, within PAIR_WINDOW_NS."""
    points = sorted(points)
    times = [t for t, _ in points]
    used = set()
    offsets = []
    for t, topic in sorted(runner):
        i = bisect.bisect_left(times, t) if after else bisect.bisect_right(times, t) - 1
        step = 1 if after else -1
        while 0 <= i < len(points):
            pt, ptopic = points[i]
            if abs(pt - t) > PAIR_WINDOW_NS:
                break
            if ptopic == topic and i not in used:
                used.add(i)
                offsets.append(pt - t)
                break
            i += step
    return offsets, len(points)


def agreement(trace_dir: str | Path) -> dict:
    """Per kind (publish, take): runner events, tracepoints, pairs, and the offsets' quantiles in us
    (tracepoint minus runner stamp: positive for a publish, negative for a take), overall and by topic."""
    trace_dir = Path(trace_dir)
    pubs, takes = _tracepoints(trace_dir / "ctf")
    runner = {"publish": defaultdict(list), "take": defaultdict(list)}
    tables = read_live(trace_dir)
    for kind, df in (("publish", tables.publishes), ("take", tables.takes)):
        for t, pid, tid, topic in df[["time_ns", "pid", "tid", "topic"]].itertuples(index=False):
            if tid == tid and tid is not None and topic not in INTERNAL_TOPICS:  # tid == tid: not NaN
                runner[kind][(int(pid), int(tid))].append((int(t), topic))
    out = {}
    for kind, points, after in (("publish", pubs, True), ("take", takes, False)):
        offsets, n_points, n_runner = [], 0, 0
        for key in set(runner[kind]) | set(points):
            rows = runner[kind].get(key, [])
            n_runner += len(rows)
            got, n = _pair(rows, points.get(key, []), after)
            n_points += n
            offsets += got
        per_topic = defaultdict(lambda: [0, 0])
        for rows in runner[kind].values():
            for _t, topic in rows:
                per_topic[topic][0] += 1
        for pts in points.values():
            for _t, topic in pts:
                per_topic[topic][1] += 1
        q = np.quantile(np.array(offsets, dtype=float) / 1e3, [0.0, 0.5, 0.99, 1.0]) if offsets else [None] * 4
        out[kind] = {"runner": n_runner, "tracepoints": n_points, "paired": len(offsets),
                     "offset_us": {"min": _r(q[0]), "median": _r(q[1]), "p99": _r(q[2]), "max": _r(q[3])},
                     "by_topic": {t: {"runner": a, "tracepoints": b} for t, (a, b) in sorted(per_topic.items())}}
    return out


def _r(v) -> float | None:
    return None if v is None else round(float(v), 1)


def summary_line(a: dict) -> str:
    parts = []
    for kind, tp in (("publish", "rcl_publish"), ("take", "rmw_take")):
        x = a[kind]
        o = x["offset_us"]
        parts.append(f"{kind}es {x['paired']} of {x['runner']} paired with {x['tracepoints']} {tp} events "
                     f"(offset median {o['median']} us, p99 {o['p99']} us)" if x["paired"]
                     else f"{kind}es: none of {x['runner']} paired with {x['tracepoints']} {tp} events")
    return "; ".join(parts).replace("takees", "takes")
