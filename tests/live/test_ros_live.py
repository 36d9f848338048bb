"""``rtsim live`` on real ROS 2 (rclpy, Fast DDS): counts, callback groups, QoS drops, Ctrl-C, refusals.

These runs are real: OS processes with rclpy nodes, the real rclpy executors and Fast DDS between
them. They need the ``ros`` extra (installed by the README's test command) and are skipped without it.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import pandas as pd
import pytest

from rtsim.errors import InputError
from rtsim.live.results import live_result
from rtsim.live.ros import env as ros_env
from rtsim.scenario import load_scenario
from rtsim.trace import load_trace

pytest.importorskip("rclpy", reason="needs the ros extra (pip install -e '.[ros]')")
from rtsim.live.ros.run import run_ros  # noqa: E402

HERE = Path(__file__).resolve().parent
DATA = HERE / "data" / "ros"
ROOT = HERE.parent.parent


def _intervals(ev: pd.DataFrame, callbacks: list[str]) -> list[tuple[int, int, str]]:
    """(start, end, callback) of every complete instance of ``callbacks``, by start."""
    out = []
    for cb in callbacks:
        st = ev[(ev["event"] == "callback_start") & (ev["callback"] == cb)].sort_values("time_ns")
        en = ev[(ev["event"] == "callback_end") & (ev["callback"] == cb)]
        for (_tid), s in st.groupby("tid"):
            e = en[en["tid"] == _tid].sort_values("time_ns")["time_ns"].to_list()
            for k, t in enumerate(s["time_ns"].to_list()):
                if k < len(e):
                    out.append((t, e[k], cb))
    return sorted(out)


def test_short_real_run_gives_the_expected_counts(tmp_path):
    sc = load_scenario(DATA / "two-callback.yaml")
    run = run_ros(sc, tmp_path / "t")
    assert not run.interrupted and run.meta["ros"]["distro"] == "jazzy"
    ev = pd.read_csv(tmp_path / "t" / "trace.csv")
    pubs = ev[(ev["event"] == "publish") & (ev["topic"] == "/in")]
    assert 73 <= len(pubs) <= 77  # 50 Hz for 1.5 s, from t = 0
    starts = ev[(ev["event"] == "callback_start") & (ev["callback"] == "on_in")]
    ends = ev[(ev["event"] == "callback_end") & (ev["callback"] == "on_in")]
    # depth 5, 2 ms of work at 50 Hz: no backlog; only the frames in flight at the stop are missing
    assert len(pubs) - 2 <= len(starts) <= len(pubs) and len(ends) >= len(starts) - 1
    taken = ev[(ev["event"] == "take") & (ev["topic"] == "/in")]
    assert set(taken["msg_id"]) <= set(pubs["msg_id"])  # the message id travelled in the header
    mids = ev[(ev["event"] == "publish") & (ev["topic"] == "/mid")]
    assert len(mids) == len(ends)
    assert (ev[ev["event"] == "callback_start"]["ready_ns"] <= ev[ev["event"] == "callback_start"]["time_ns"]).all()
    meta = json.loads((tmp_path / "t" / "meta.json").read_text())
    assert meta["format"] == "rtsim-live" and set(meta["processes"]) == {"front", "back"}
    assert meta["ros"]["rmw"] == "rmw_fastrtps_cpp"
    # the processes were separate OS processes
    assert len({meta["processes"][p]["pid"] for p in ("front", "back")}) == 2
    # rtsim trace import reads it, message links included, and the chain completed for each frame
    tables = load_trace(tmp_path / "t")
    assert not tables.meta["callbacks_without_end"] or tables.meta["callbacks_without_end"] <= 2
    assert len(tables.links) >= len(mids) - 2
    s = live_result(tmp_path / "t").summary()
    assert s["chains"]["e2e"]["count"] >= len(pubs) - 3
    assert s["chains"]["e2e"]["p50_ms"] > 3.0  # 2 ms + 1..3 ms of work: never faster


def test_callback_groups_on_the_multi_threaded_executor(tmp_path):
    sc = load_scenario(DATA / "groups.yaml")
    run_ros(sc, tmp_path / "t")
    ev = pd.read_csv(tmp_path / "t" / "trace.csv")
    excl = _intervals(ev, ["on_timer", "on_in"])
    # (few or many: this executor can collapse under the interpreter lock, see docs/executors.md)
    assert sum(1 for *_x, cb in excl if cb == "on_timer") >= 5 and sum(1 for *_x, cb in excl if cb == "on_in") >= 5
    # one mutually exclusive group: no two of its instances ever overlap, on whichever threads
    busy_until, overlaps = 0, 0
    for start, end, _cb in excl:
        overlaps += start < busy_until
        busy_until = max(busy_until, end)
    assert overlaps == 0
    assert len(set(ev[ev["callback"].isin(["on_timer", "on_in"])]["tid"].dropna())) >= 2  # several threads ran them
    # a reentrant group: 45 ms of work every 20 ms, so its instances run at once on several threads
    reent = _intervals(ev, ["on_fast"])
    assert len(reent) >= 10
    concurrent = sum(1 for a, b in zip(reent, reent[1:], strict=False) if b[0] < a[1])
    assert concurrent >= 3


def test_keep_last_depth_one_drops_under_overload_as_predicted(tmp_path):
    from rtsim.engine import simulate

    path = DATA / "keep-last.yaml"
    run_ros(load_scenario(path), tmp_path / "t")
    summary = live_result(tmp_path / "t").summary()
    live = summary["topics"]["/in"]
    # the simulator, given the callback's execution time as measured in this run (a shared machine
    # stretches the 30 ms burn), predicts which frames KEEP_LAST depth 1 overwrites
    exec_ms = summary["callbacks"]["det/on_in"]["exec_mean_ms"]
    measured = tmp_path / "measured.yaml"
    measured.write_text(path.read_text().replace("value: 30", f"value: {exec_ms:.3f}"))
    sim = simulate(load_scenario(measured)).summary()["topics"]["/in"]
    live_frac = live["dropped"] / live["published"]
    sim_frac = sim["dropped"] / sim["published"]
    # 30 ms or more of work per 20 ms frame: at most two of every three frames can be taken
    assert sim_frac >= 0.25 and live_frac >= 0.25
    assert abs(live_frac - sim_frac) < 0.1, (exec_ms, live, sim)
    assert live["taken"] + live["dropped"] <= live["published"]


def test_ctrl_c_leaves_a_complete_trace_up_to_then(tmp_path):
    out = tmp_path / "t"
    cmd = [sys.executable, "-m", "rtsim", "live", str(DATA / "two-callback.yaml"), "--trace-out", str(out),
           "--duration", "60"]
    p = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    parts = out / "parts"
    while time.monotonic() < deadline:  # wait until the run is going: a callback end was flushed
        if parts.exists() and any("callback_end" in f.read_text() for f in parts.glob("*.trace.csv")):
            break
        time.sleep(0.1)
    time.sleep(1.0)
    t_int = time.monotonic()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert time.monotonic() - t_int < 15
    assert p.returncode == 130, err
    assert "interrupted" in err and str(out) in err and "Traceback" not in err
    meta = json.loads((out / "meta.json").read_text())
    assert meta["interrupted"] is True and meta["elapsed_s"] < 50
    ev = pd.read_csv(out / "trace.csv")
    pubs = ev[(ev["event"] == "publish") & (ev["topic"] == "/in")]
    assert abs(len(pubs) - meta["elapsed_s"] * 50) <= 3
    last = ev["time_ns"].max()
    early = pubs[pubs["time_ns"] < last - 500_000_000]
    taken = set(ev.loc[(ev["event"] == "take") & (ev["topic"] == "/in"), "msg_id"])
    assert set(early["msg_id"]) <= taken
    # no process of the run is left behind
    for info in meta["processes"].values():
        assert not Path(f"/proc/{info['pid']}").exists() or "zombie" in Path(f"/proc/{info['pid']}/status").read_text()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "rtsim", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)


@pytest.mark.parametrize("extra, field", [
    ((HERE / "data" / "two-callback.yaml",), "processes.front.runtime"),  # rclcpp without --emulate
    ((DATA / "two-callback.yaml", "--set", "distro=rolling"), "distro"),  # not a distro rtsim knows
    ((DATA / "two-callback.yaml", "--set", "distro=humble"), "distro"),  # a distro not installed
])
def test_what_real_ros_cannot_run_is_one_clear_line(tmp_path, extra, field):
    p = _cli("live", *extra, "--trace-out", tmp_path / "t", "--duration", "1")
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in p.stderr
    assert not (tmp_path / "t" / "trace.csv").exists()


def test_ros_not_installed_names_the_install_step(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(ros_env.metadata, "version", missing)
    with pytest.raises(InputError) as exc:
        ros_env.check_distro("jazzy")
    assert "ROS 2 is not installed" in str(exc.value) and "pip install ros-jazzy-rclpy" in str(exc.value)


def test_domain_ids_stay_in_the_default_port_range():
    assert 1 <= ros_env.pick_domain_id() <= 100
    env = ros_env.ros_environment(7)
    assert env["ROS_DOMAIN_ID"] == "7" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


def test_a_study_runs_real_and_simulated_side_by_side(tmp_path):
    out = tmp_path / "s"
    p = _cli("study", DATA / "study.yaml", "--out", out)
    assert p.returncode == 0, p.stderr
    assert f"wrote {out}/study.json" in p.stderr
    res = json.loads((out / "study.json").read_text())
    (cfg,) = res["configurations"]
    (point,) = cfg["points"]
    assert point["rate_hz"] == 50 and len(point["live"]) == 1
    live, sim = point["live"][0], point["sim"]
    assert live["count"] > 50 and sim["count"] > 50  # 1.5 s measured at 50 Hz
    assert point["below_onset"] and set(point["meets"]) == {"mean", "p95"}
    assert abs(live["work_cost_ratio"] - 1.0) < 0.5  # burners burn what the models drew
    page = (out / "study.md").read_text()
    assert "## two callbacks" in page and "| 50 |" in page
    # the page again from the stored results, no runs
    (out / "study.md").unlink()
    p = _cli("study", DATA / "study.yaml", "--out", out, "--report-from", out / "study.json")
    assert p.returncode == 0 and (out / "study.md").read_text() == page


def test_a_study_of_real_stages_profiles_them_again_and_simulates_on_the_live_stage_times(tmp_path):
    out = tmp_path / "s"
    p = _cli("study", DATA / "study-stages.yaml", "--out", out)
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "study.json").read_text())
    (cfg,) = res["configurations"]
    (point,) = cfg["points"]
    # the profile measured again back to back, and paced at the point's rate
    (again,) = cfg["profiles"]
    (paced,) = cfg["paced_profiles"]
    assert again["rate_hz"] is None and paced["rate_hz"] == 40
    assert Path(paced["measured"]).name == "of-S-f32-40hz.csv" and Path(paced["measured"]).exists()
    # malloc: steady reached the profiles it measured and the live run
    from rtsim.profiles.io import load_profile as _load

    assert res["malloc"] == "steady" and _load(Path(paced["measured"])).metadata["malloc"]["malloc"] == "steady"
    assert [lv["malloc"] for lv in point["live"]] == ["steady"]
    # the second simulation reads every stage's CPU times from the live run: one sample per instance
    given = [g for g in point["given_work_sets"] if ".ms.profile=" in g]
    orders = [g for g in point["given_work_sets"] if g.endswith(".ms.order=sequence")]
    assert len(given) == len(orders) == 5  # replayed in the live instances' order
    assert point["sim_given_work"]["count"] > 50 and "error_given_work" in point
    from rtsim.profiles.io import load_profile

    prof = load_profile(Path(given[0].split("=", 1)[1]))
    flows = prof.stage_samples("of.flow", "cpu_ms")
    assert abs(len(flows) - point["live"][0]["count"]) <= 3 and (flows > 0).all()
    assert "error given the live stage times" in (out / "study.md").read_text()


def test_the_events_executor_runs_every_frame(tmp_path):
    sc = load_scenario(DATA / "two-callback.yaml", ["processes.front.executor.kind=events",
                                                    "processes.back.executor.kind=events"])
    run_ros(sc, tmp_path / "t")
    s = live_result(tmp_path / "t").summary()
    assert s["topics"]["/in"]["published"] >= 70
    # (the frames still in flight when the run stopped are not done)
    assert s["chains"]["e2e"]["count"] >= s["topics"]["/in"]["published"] - 6


def test_optical_flow_chain_runs_each_encoder_in_its_own_process(tmp_path):
    # the paper's Chain-MT of the optical-flow detector on real stages: each encoder's process scores
    # its own direction (its share of the summed KL), and the chain with two ends completes once both
    # have processed a frame, at the later of the two (the ends are in different processes)
    run_ros(load_scenario(DATA / "of-chain.yaml"), tmp_path / "t")
    ev = pd.read_csv(tmp_path / "t" / "trace.csv")
    ends = ev[ev["event"] == "callback_end"]
    assert ends.groupby("process").size().to_dict().keys() == {"preprocess", "encoder_h", "encoder_v"}
    s = live_result(tmp_path / "t").summary()
    both, h = s["chains"]["e2e"], s["chains"]["e2e_h"]
    assert both["count"] >= 10 and both["count"] <= h["count"]
    assert both["mean_ms"] >= h["mean_ms"]  # the later end of each frame, never the earlier one
    x = pd.read_csv(tmp_path / "t" / "extra.csv")
    assert (x["kind"] == "chain_end").sum() >= 2 * both["count"]
