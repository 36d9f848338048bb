"""Overhead sensitivity: each group of the platform's overheads scaled, one at a time."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rtsim.engine.sensitivity import overhead_sensitivity
from rtsim.platform import OVERHEAD_GROUPS, load_platform, scaled_overheads
from rtsim.scenario.model import Scenario

ROOT = Path(__file__).resolve().parents[2]


def _two_processes(transport: dict | None = None, executor: dict | None = None) -> Scenario:
    """A frame every 100 ms, 2 ms of work in one process, 1 ms in another: nothing ever waits."""
    plat = {"cores": 2}
    if transport:
        plat["transport"] = transport
    if executor:
        plat["executor"] = executor
    work = lambda ms: [{"ms": {"dist": "constant", "value": ms}}]  # noqa: E731
    return Scenario.model_validate({
        "name": "two-processes", "platform": plat, "run": {"duration_s": 3, "warmup_s": 0, "seed": 1},
        "sources": [{"name": "cam", "topic": "/in", "rate_hz": 10}],
        "processes": [
            {"name": "a", "nodes": [{"name": "a", "callbacks": [
                {"name": "on_in", "subscribe": "/in", "work": work(2), "publish": [{"topic": "/mid", "bytes": 1024}]}]}]},
            {"name": "b", "nodes": [{"name": "b", "callbacks": [{"name": "on_mid", "subscribe": "/mid", "work": work(1)}]}]}],
        "chains": [{"name": "e2e", "from": "/in", "to": "b/on_mid"}]})


def test_each_group_scales_only_its_own_costs():
    plat = load_platform(ROOT / "profiles" / "platforms" / "x86-dev-live.yaml")
    for group in OVERHEAD_GROUPS:
        p = scaled_overheads(plat, group, 3.0)
        same = {"executor": p.executor == plat.executor,
                "latency": (p.transport.inter_process, p.transport.intra_process)
                == (plat.transport.inter_process, plat.transport.intra_process),
                "receive": p.transport.receive == plat.transport.receive,
                "serialize": p.transport.serialize == plat.transport.serialize}
        assert [g for g, s in same.items() if not s] == [group]
        assert p.scheduler == plat.scheduler and p.cores == plat.cores
    assert scaled_overheads(plat, "executor", 3.0).executor.wakeup_us == pytest.approx(3 * plat.executor.wakeup_us)
    assert scaled_overheads(plat, "receive", 0.5).transport.receive.per_kib_us == \
        pytest.approx(0.5 * plat.transport.receive.per_kib_us)


def test_a_pure_delay_moves_the_latency_by_its_change():
    # 0.5 ms (+ 0.1 ms per KiB) from publish to delivery, no contention: the camera's empty frame
    # 0.5 ms and the 1 KiB message 0.6 ms, so 1.1 ms of the chain's 4.1; halving the group takes
    # 0.55 ms off every instance, doubling it adds 1.1 ms; the other groups cost nothing, not varied
    sc = _two_processes(transport={"inter_process": {"fixed_us": 500, "per_kib_us": 100}})
    out = overhead_sensitivity(sc, 2.0)
    assert out["groups"] == ["latency"] and set(out["variants"]) == {"as calibrated", "latency x0.5", "latency x2"}
    e2e = {n: v["chains"]["e2e"]["mean_ms"] for n, v in out["variants"].items()}
    assert e2e["as calibrated"] == pytest.approx(4.1, abs=1e-6)
    assert e2e["latency x0.5"] == pytest.approx(3.55, abs=1e-6) and e2e["latency x2"] == pytest.approx(5.2, abs=1e-6)
    c = out["chains"]["e2e"]
    assert c["mean_ms"] == pytest.approx([3.55, 5.2]) and (c["lowest_p95"], c["highest_p95"]) == ("latency x0.5", "latency x2")


def test_the_executor_group_adds_its_wake_up_to_each_callback():
    sc = _two_processes(executor={"wakeup_us": 200})
    out = overhead_sensitivity(sc, 4.0)
    e2e = {n: v["chains"]["e2e"]["mean_ms"] for n, v in out["variants"].items()}
    # two callbacks each woken once per frame: 0.4 ms as calibrated, 0.1 ms at x0.25, 1.6 ms at x4
    assert e2e["as calibrated"] - 3.0 == pytest.approx(0.4, abs=1e-6)
    assert e2e["executor x0.25"] - 3.0 == pytest.approx(0.1, abs=1e-6)
    assert e2e["executor x4"] - 3.0 == pytest.approx(1.6, abs=1e-6)


def test_nothing_to_vary_without_overheads():
    out = overhead_sensitivity(_two_processes(), 2.0)
    assert out["groups"] == [] and list(out["variants"]) == ["as calibrated"]
    assert out["chains"]["e2e"]["mean_ms"] == pytest.approx([3.0, 3.0])


def test_the_factor_must_exceed_one():
    with pytest.raises(ValueError, match="above 1"):
        overhead_sensitivity(_two_processes(), 1.0)


def rtsim(*args):
    return subprocess.run([sys.executable, "-m", "rtsim", *map(str, args)], capture_output=True, text=True, cwd=ROOT)


def test_simulate_reports_the_ranges(tmp_path):
    sc = ROOT / "scenarios" / "paper" / "of" / "rpi-cpu" / "L-f32-chain-mt-keep-last.yaml"
    p = rtsim("simulate", sc, "--duration", "6", "--overhead-sensitivity", "1.5", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert {"scenario", "chains", "callbacks", "topics", "input_hz", "output_hz"} <= set(out)  # the contract, kept
    sens = out["sensitivity"]
    assert sens["factor"] == 1.5 and len(sens["variants"]) == 1 + 2 * len(sens["groups"])
    lo, hi = sens["chains"]["e2e"]["mean_ms"]
    assert lo <= out["chains"]["e2e"]["mean_ms"] <= hi and hi > lo
    assert "overhead sensitivity:" in p.stderr  # progress
    md = rtsim("simulate", sc, "--duration", "6", "--overhead-sensitivity", "--out", tmp_path / "rep")
    assert md.returncode == 0 and "Overhead sensitivity (each group of the platform's overheads x0.5 and x2" in md.stdout
    stored = json.loads((tmp_path / "rep" / "sensitivity.json").read_text())
    assert stored["factor"] == 2 and len(stored["variants"]) == len(sens["variants"]) and "sensitivity.json" in md.stderr


def test_simulate_rejects_a_factor_not_above_one():
    p = rtsim("simulate", ROOT / "scenarios" / "examples" / "two-stage.yaml", "--overhead-sensitivity", "0.5")
    assert p.returncode == 2 and "--overhead-sensitivity" in p.stderr and "above 1" in p.stderr
    assert "Traceback" not in p.stderr


# -- the scenario field ``overheads`` (what --set and --grid vary) ----------------------------------

def _raw(overheads=None) -> dict:
    sc = _two_processes(transport={"inter_process": {"fixed_us": 500, "per_kib_us": 100}},
                        executor={"wakeup_us": 200})
    raw = sc.model_dump(mode="json", exclude={"platform"})
    raw["platform"] = {"cores": 2, "transport": {"inter_process": {"fixed_us": 500, "per_kib_us": 100}},
                       "executor": {"wakeup_us": 200}}
    if overheads is not None:
        raw["overheads"] = overheads
    return raw


def test_the_overheads_field_scales_the_platform_groups():
    from rtsim.scenario.load import scenario_from_dict

    sc = scenario_from_dict(_raw({"executor": 3, "latency": 0.5}))
    assert sc.platform.executor.wakeup_us == pytest.approx(600)
    assert sc.platform.transport.inter_process.fixed_us == pytest.approx(250)
    assert sc.platform.transport.inter_process.per_kib_us == pytest.approx(50)
    assert sc.meta["overheads"] == {"executor": 3.0, "latency": 0.5}
    # a scenario written back out and read again is not scaled twice
    again = scenario_from_dict(sc.model_dump(mode="json"))
    assert again.platform.executor.wakeup_us == pytest.approx(600)
    # scaled again on purpose: the platform and the record both compound
    twice = scenario_from_dict({**sc.model_dump(mode="json"), "overheads": {"executor": 2}})
    assert twice.platform.executor.wakeup_us == pytest.approx(1200)
    assert twice.meta["overheads"] == {"executor": 6.0, "latency": 0.5}


def test_overheads_set_on_the_command_line_move_the_latency(tmp_path):
    import yaml

    from rtsim.engine import simulate
    from rtsim.scenario import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(_raw()))
    base = simulate(load_scenario(path)).summary()["chains"]["e2e"]["mean_ms"]
    doubled = simulate(load_scenario(path, ["overheads.latency=2"])).summary()["chains"]["e2e"]["mean_ms"]
    assert doubled - base == pytest.approx(1.1, abs=1e-6)  # the chain's 1.1 ms of latency, once more


@pytest.mark.parametrize("value, field, reason", [
    ({"serialise": 2}, "overheads.serialise", "unknown overhead group"),
    ({"receive": 0}, "overheads.receive", "must be a number above 0"),
    ({"executor": "fast"}, "overheads.executor", "must be a number above 0"),
    ({"latency": float("inf")}, "overheads.latency", "must be a number above 0"),
    (2, "overheads", "must be a mapping"),
])
def test_bad_overheads_name_the_field(value, field, reason):
    from rtsim.errors import ScenarioError
    from rtsim.scenario.load import scenario_from_dict

    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(_raw(value), file="s.yaml")
    assert exc.value.field == field and reason in exc.value.reason


def test_a_sweep_over_overheads_gives_each_its_onset(tmp_path):
    sc = ROOT / "scenarios" / "paper" / "of" / "rpi-cpu" / "L-f32-chain-mt-keep-last.yaml"
    p = rtsim("sweep", sc, "--rates", "1:6:1", "--grid", "overheads.serialize=0.5,2", "--duration", "20",
              "--store", tmp_path / "store", "--jobs", "1", "--json")
    assert p.returncode == 0, p.stderr
    onsets = {o["grid"]["overheads.serialize"]: o["backlog_onset_hz"] for o in json.loads(p.stdout)["onsets"]}
    assert onsets[0.5] > 2 * onsets[2]  # halving the serialisation more than doubles the sustainable rate
