"""Replaying measured execution times in their order: ``{dist: empirical, order: sequence}`` and
``rtsim trace model --work replay``."""

from __future__ import annotations

import numpy as np
import pytest

from rtsim.errors import InputError
from rtsim.scenario import scenario_from_dict
from rtsim.timemodels import Empirical
from tests.engine.helpers import one_callback, run


def test_sequence_replays_in_order_cycles_and_leaves_the_generator_alone():
    model = Empirical([3.0, 1.0, 2.0], order="sequence")
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    assert [model.sample(rng) for _ in range(7)] == [3.0, 1.0, 2.0, 3.0, 1.0, 2.0, 3.0]
    assert rng.bit_generator.state == state
    with pytest.raises(ValueError, match="order"):
        Empirical([1.0], order="backwards")


def test_a_replayed_callback_runs_its_samples_in_order():
    samples = [4.0, 1.0, 7.0, 2.5, 5.5, 3.0]
    data = one_callback(20.0, 1.0, duration_s=1.0, warmup_s=0.0)
    data["processes"][0]["nodes"][0]["callbacks"][0]["work"] = [
        {"resource": "cpu", "ms": {"dist": "empirical", "samples": samples, "order": "sequence"}}]
    cb = run(data, seed=9).measured_callbacks()
    exec_ms = cb.sort_values("start_ns")["exec_ns"].to_numpy() / 1e6
    expect = np.resize(samples, len(exec_ms))  # cycles after the last sample
    # each instance runs alone (period 50 ms): its execution time is its sample plus the executor's
    # fixed dispatch cost, the same for every instance
    assert len(exec_ms) >= 12
    assert np.ptp(exec_ms - expect) < 1e-3
    # another seed changes nothing that is replayed
    again = run(data, seed=10).measured_callbacks().sort_values("start_ns")["exec_ns"].to_numpy() / 1e6
    assert np.allclose(again[: len(exec_ms)], exec_ms[: len(again)])


def test_an_unknown_order_is_an_input_error():
    data = one_callback(20.0, 1.0)
    data["processes"][0]["nodes"][0]["callbacks"][0]["work"] = [
        {"resource": "cpu", "ms": {"dist": "empirical", "samples": [1.0], "order": "backwards"}}]
    with pytest.raises(InputError) as err:
        scenario_from_dict(data)
    assert "order" in str(err.value)


def test_trace_model_replay_keeps_the_instances_order(tmp_path):
    from rtsim.trace import load_trace
    from rtsim.trace.export import export_simulation
    from rtsim.trace.model import scenario_from_trace

    data = one_callback(20.0, 1.0, duration_s=2.0, warmup_s=0.0)
    data["processes"][0]["nodes"][0]["callbacks"][0]["work"] = [
        {"resource": "cpu", "ms": {"dist": "lognormal", "mean": 6.0, "std": 2.0}}]
    sc = scenario_from_dict(data)
    res = run(data, seed=4)
    tables = load_trace(export_simulation(res, sc, tmp_path / "live"))
    modelled = scenario_from_trace(tables, work="replay")
    work = modelled["processes"][0]["nodes"][0]["callbacks"][0]["work"][0]["ms"]
    measured = tables.callbacks.sort_values("start_ns")["exec_ns"].to_numpy() / 1e6
    assert work["order"] == "sequence"
    assert work["samples"] == pytest.approx(list(measured), abs=1e-6)
    # re-simulated, the callback runs the trace's sequence again (plus the modelled platform's costs)
    again = simulate_modelled(modelled)
    assert np.ptp(again[: len(measured)] - measured[: len(again)]) < 0.05


def simulate_modelled(data: dict) -> np.ndarray:
    cb = run(data, seed=1).measured_callbacks().sort_values("start_ns")
    return cb["exec_ns"].to_numpy() / 1e6


def test_a_profile_stage_replays_its_frames_in_order(tmp_path):
    import pandas as pd

    from rtsim.profiles.io import save_profile

    values = [4.0, 1.0, 7.0, 2.5, 5.5, 3.0]
    prof = tmp_path / "p.csv"
    save_profile(prof, {"platform": "x86-dev", "method": "measured"},
                 pd.DataFrame({"stage": "s", "frame": range(6), "wall_ms": values, "cpu_ms": values, "threads": 1,
                               "gil_released": pd.NA}))
    data = one_callback(20.0, 1.0, duration_s=1.0, warmup_s=0.0)
    seg = {"resource": "cpu", "ms": {"profile": str(prof), "stage": "s", "column": "cpu_ms", "order": "sequence"},
           "measured_on": "x86-dev"}
    data["platform"] = "x86-dev"
    data["processes"][0]["nodes"][0]["callbacks"][0]["work"] = [seg]
    cb = run(data, seed=9).measured_callbacks()
    exec_ms = cb.sort_values("start_ns")["exec_ns"].to_numpy() / 1e6
    assert np.ptp(exec_ms - np.resize(values, len(exec_ms))) < 1e-3
    # a fitted model has no order to replay
    seg["ms"]["model"] = "fitted"
    with pytest.raises(InputError) as err:
        scenario_from_dict(data)
    assert "sequence" in str(err.value)
