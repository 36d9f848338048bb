"""The stored live studies re-simulated without and with the hand-over on the writer's core.

For each stored run of benchmarks/live_validation.py, every simulation is made again by the current
engine on the study's own stored platform (its calibration; ``resimulate``), once with the three
fields of docs/executors.md, "Hand-over on the writer's core", off (``transport.local_handover``,
``scheduler.handover_next``, ``scheduler.protect_writer_slice``) and once with them on. Prints, per
study, the below-onset mean and p95 and the onset verdicts (of 14) and the pinned OF Chain-MT's
errors, as a Markdown table. No live runs: simulation only (about 4 minutes).

    PYTHONPATH=. python benchmarks/writer_core_handover.py [--studies=-study11,-study16,...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.live_validation import resimulate, summarise  # noqa: E402

RULES = {"off": ({"handover_next": False, "protect_writer_slice": False}, {"local_handover": False}),
         "on": ({"handover_next": True, "protect_writer_slice": True}, {"local_handover": True})}
STUDIES = "-study11,-study16,-study17,-study18,-study19,-study20,,-study22"  # "" is benchmarks/results/live-validation.json


def verdicts(study: dict, rules: str) -> dict:
    sched, transport = RULES[rules]
    st = json.loads(json.dumps(study))
    st["platform"].setdefault("scheduler", {}).update(sched)
    st["platform"].setdefault("transport", {}).update(transport)
    out = {"mean": 0, "p95": 0, "onset": 0, "n": 0, "pinned": None}
    for e in resimulate(st, progress=lambda _s: None)["results"]:
        s = summarise(e)
        out["n"] += 1
        out["mean"] += abs(s["below"]["mean_ms"]["err"]) <= 0.10
        out["p95"] += abs(s["below"]["p95_ms"]["err"]) <= 0.15
        out["onset"] += abs(s["onset"]["err"]) <= 0.10
        if (e["detector"], e["graph"], e["cores"]) == ("of", "chain-mt-pinned", 2):
            out["pinned"] = (s["below"]["mean_ms"]["err"], s["below"]["p95_ms"]["err"], s["onset"]["err"])
    return out


def _cell(v: dict) -> str:
    cell = f"{v['mean']} / {v['p95']} / {v['onset']}"
    if v["pinned"] is not None:
        cell += "; pinned " + " / ".join(f"{100 * x:+.1f} %" for x in v["pinned"])
    return cell


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--studies", default=STUDIES, help="suffixes of benchmarks/results/live-validation*.json, "
                                                      "comma separated ('' the reference)")
    args = ap.parse_args()
    print("| study | without: below mean / p95 / onset of 14; pinned OF Chain-MT mean / p95 / onset | with |")
    print("|---|---|---|")
    for name in args.studies.split(","):
        path = ROOT / "benchmarks" / "results" / f"live-validation{name}.json"
        study = json.loads(path.read_text())
        row = [_cell(verdicts(study, r)) for r in ("off", "on")]
        print(f"| {path.name} | {row[0]} | {row[1]} |", flush=True)


if __name__ == "__main__":
    main()
