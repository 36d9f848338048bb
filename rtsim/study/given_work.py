"""A study point simulated again on the detector-stage times its own live runs measured.

The simulator takes execution times as input. A point's error against live therefore has two parts:
how far the stage times the simulation drew (a profile) are from what the stages took in the live
runs, and how far the model of the executor, the lock, the scheduler and the middleware is from
rclpy's. The second simulation separates them: every real detector stage's segment reads the CPU
times that stage took in this point's live runs (recorded per instance in the trace), replayed in the
order the live instances took them (``order: sequence``: measured here, a stage's CPU time per frame
has a lag-1 autocorrelation of 0.65-0.77 and still 0.3-0.5 ten frames apart, so slow frames come in
runs that independent draws would scatter), everything else is as in the first. Its error is the
model's, given the work.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from rtsim.live.results import live_work_costs
from rtsim.profiles.io import save_profile
from rtsim.scenario.model import ProfileTime


def add_live_stage_times(trace: Path, acc: dict) -> None:
    """Add the CPU ms of every real stage instance in ``trace`` after its warm-up to
    ``acc[(callback key, segment)]``."""
    for key, costs in live_work_costs(trace, after_warmup=True).items():
        for index, values in costs["stages"].items():
            acc.setdefault((key, index), []).extend(float(v) for v in values)


def given_work_sets(scenario, acc: dict, out_dir: Path, name: str, platform: str) -> list[str]:
    """One profile per callback of the live stage times in ``acc`` (written to ``out_dir`` as
    ``name``-callback.csv) and the ``--set`` overrides that point each stage segment at it; [] when
    the runs recorded no stage times."""
    sets: list[str] = []
    for i, proc in enumerate(scenario.processes):
        for j, node in enumerate(proc.nodes):
            for k, cb in enumerate(node.callbacks):
                key = f"{node.name}/{cb.name}"
                rows, paths = [], []
                for m, seg in enumerate(cb.work):
                    values = acc.get((key, m))
                    if not isinstance(seg.ms, ProfileTime) or not values:
                        continue
                    rows += [(seg.ms.stage, n, v, v, 1, pd.NA) for n, v in enumerate(values)]
                    paths.append(f"processes.{i}.nodes.{j}.callbacks.{k}.work.{m}.ms.profile")
                if not rows:
                    continue
                out_dir.mkdir(parents=True, exist_ok=True)
                dest = out_dir / f"{name}-{_slug(key)}.csv"
                samples = pd.DataFrame(rows, columns=["stage", "frame", "wall_ms", "cpu_ms", "threads",
                                                      "gil_released"])
                save_profile(dest, {"platform": platform, "method": "measured",
                                    "source": "the CPU time of each real stage instance in the point's live runs"},
                             samples)
                # replayed in the order the live instances took them: the runs of slow instances stay
                sets += [f"{path}={dest}" for path in paths] + [f"{path[:-len('profile')]}order=sequence"
                                                               for path in paths]
    return sets


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in text.lower()).strip("-")
