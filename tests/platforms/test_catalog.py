"""The platform catalog: every platform loads, every number has a provenance, bad input is named."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from rtsim.errors import InputError
from rtsim.platform import (
    CATALOG_DIR,
    catalog_names,
    check_provenance,
    load_platform,
    missing_provenance,
    platform_from_dict,
    platform_numbers,
)
from rtsim.platforms.serialization import fit_components, load_measurement, transport_tables

REQUIRED = {"jetson-nano-2gb", "rpi4b", "rpi4b-coral", "x86-dev"}


def test_catalog_has_the_platforms_the_design_names():
    assert REQUIRED <= set(catalog_names())


@pytest.mark.parametrize("name", sorted(REQUIRED))
def test_every_number_has_a_provenance(name):
    p = load_platform(name)
    assert p.name == name
    assert missing_provenance(p) == []
    for key, prov in p.provenance.items():
        assert prov.kind in {"measured", "datasheet", "derived", "estimated"} and prov.source.strip(), key
    # a catalogued platform says something: several numbers differ from the defaults
    assert sum(differs for _, differs in platform_numbers(p).values()) >= 5


def test_speeds_are_relative_to_x86_dev():
    ref = load_platform("x86-dev")
    assert ref.cpu.speed == 1.0
    for name in ("rpi4b", "rpi4b-coral", "jetson-nano-2gb"):
        p = load_platform(name)
        assert p.cpu.reference == "x86-dev" and 0 < p.cpu.speed < 1
        assert p.cpu_scale_from(ref) > 1  # x86-dev times grow on the boards


def test_accelerators():
    tpu = load_platform("rpi4b-coral").accelerator("tpu")
    gpu = load_platform("jetson-nano-2gb").accelerator("gpu")
    assert tpu is not None and tpu.name == "edgetpu" and not tpu.blocks_core
    assert gpu is not None and gpu.blocks_core
    assert load_platform("rpi4b").accelerator("tpu") is None
    for acc in (tpu, gpu):
        small, big = acc.transfer_ms(1024, "h2d"), acc.transfer_ms(4 * 1024 * 1024, "h2d")
        assert 0 < small < big
    # USB is much slower than a copy within the Jetson's shared DRAM
    assert tpu.transfer_ms(1 << 20, "h2d") > 10 * gpu.transfer_ms(1 << 20, "h2d")


def test_jetson_memory():
    m = load_platform("jetson-nano-2gb").memory
    assert m.total_mb == 2048 and m.swap == "zram" and m.pressure_slowdown > 1


def test_serialization_tables_follow_the_measurement(root):
    """The YAMLs hold the measured fits (x86-dev) and the same fits over cpu.speed (the boards)."""
    fits = fit_components(load_measurement(root / "profiles/measurements/serialization-x86-dev.json"))
    for name in ("x86-dev", "rpi4b", "rpi4b-coral", "jetson-nano-2gb"):
        p = load_platform(name)
        want = transport_tables(fits, 1.0 / p.cpu.speed)
        for direction in ("serialize", "deserialize"):
            got = getattr(p.transport, direction)
            assert set(got) == {"rclcpp", "rclpy", "rclpy_list"}
            for key, cost in want[direction].items():
                assert got[key].fixed_us == pytest.approx(cost.fixed_us, abs=2e-3), (name, direction, key)
                assert got[key].per_kib_us == pytest.approx(cost.per_kib_us, rel=1e-3, abs=1e-5), (name, direction, key)


def test_python_lists_cost_far_more_than_cpp():
    t = load_platform("rpi4b").transport
    nbytes = 824 * 1024  # one flow message of the paper's chained OF graph
    cpp = t.serialize_us("rclcpp", "bytes", nbytes)
    py_list = t.serialize_us("rclpy", "python_list", nbytes)
    py_buf = t.serialize_us("rclpy", "bytes", nbytes)
    assert py_list > 50 * cpp and py_list > 20 * py_buf
    assert py_list > 10 * t.inter_process.us(nbytes)


def test_unknown_platform():
    with pytest.raises(InputError, match="unknown platform 'no-such-board'") as exc:
        load_platform("no-such-board")
    assert "rpi4b" in str(exc.value)  # the message lists what is known


def test_unknown_platform_cli(root):
    out = subprocess.run([sys.executable, "-m", "rtsim", "platform", "show", "no-such-board"],
                         capture_output=True, text=True, cwd=root, check=False)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and out.stderr.startswith("rtsim: error:")
    assert "unknown platform 'no-such-board'" in out.stderr


def _copy_catalog(tmp_path, name="rpi4b"):
    data = yaml.safe_load((CATALOG_DIR / f"{name}.yaml").read_text())
    return data, tmp_path / f"{name}.yaml"


def test_missing_provenance_is_a_clear_error(tmp_path):
    data, path = _copy_catalog(tmp_path)
    del data["provenance"]["cpu.speed"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as exc:
        load_platform("rpi4b", catalog_dir=tmp_path)
    assert exc.value.field == "cpu.speed"
    assert exc.value.file == str(path)
    assert "number without a provenance" in str(exc.value)


def test_prefix_provenance_covers_the_fields_below_it(tmp_path):
    data, path = _copy_catalog(tmp_path)
    del data["provenance"]["transport.serialize"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as exc:
        load_platform("rpi4b", catalog_dir=tmp_path)
    assert exc.value.field.startswith("transport.serialize.")
    assert "more" in str(exc.value)  # several numbers lost their provenance together


def test_provenance_for_no_field(tmp_path):
    data, path = _copy_catalog(tmp_path)
    data["provenance"]["cpu.sped"] = {"kind": "estimated", "source": "typo"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError, match="provenance for a field this platform does not have") as exc:
        load_platform("rpi4b", catalog_dir=tmp_path)
    assert exc.value.field == "provenance.cpu.sped"


def test_bad_provenance_kind(tmp_path):
    data, path = _copy_catalog(tmp_path)
    data["provenance"]["cores"] = {"kind": "guessed", "source": "x"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as exc:
        load_platform("rpi4b", catalog_dir=tmp_path)
    assert exc.value.field == "provenance.cores.kind"


def test_base_platform_inherits_provenance_and_checks_its_own(tmp_path):
    (tmp_path / "rpi4b.yaml").write_text((CATALOG_DIR / "rpi4b.yaml").read_text())
    child = yaml.safe_load((CATALOG_DIR / "rpi4b-coral.yaml").read_text())
    del child["provenance"]["accelerators.edgetpu.h2d_mb_s"]
    (tmp_path / "rpi4b-coral.yaml").write_text(yaml.safe_dump(child))
    with pytest.raises(InputError) as exc:
        load_platform("rpi4b-coral", catalog_dir=tmp_path)
    assert exc.value.field == "accelerators.edgetpu.h2d_mb_s"


def test_inline_and_user_files_need_no_provenance(tmp_path):
    p = platform_from_dict({"cores": 2})
    assert p.cores == 2 and p.provenance == {}
    assert missing_provenance(p) == ["cores"]  # the check exists, but only catalogued files must pass it
    user = tmp_path / "my-board.yaml"
    user.write_text("cores: 8\ncpu: {speed: 0.5}\n")
    assert load_platform(str(user)).cores == 8
    with pytest.raises(InputError) as exc:
        load_platform(str(user), require_provenance=True)
    assert exc.value.field == "cores"
    check_provenance(load_platform("x86-dev"))


def test_scenario_names_a_catalogued_platform(root, tmp_path):
    from rtsim.scenario.load import load_scenario

    text = (root / "scenarios/examples/two-stage.yaml").read_text().replace("platform: {cores: 2}", "platform: rpi4b-coral")
    f = tmp_path / "s.yaml"
    f.write_text(text)
    s = load_scenario(f)
    assert s.platform.name == "rpi4b-coral" and s.platform.accelerator("edgetpu") is not None


def test_cli_list_and_show(root):
    out = subprocess.run([sys.executable, "-m", "rtsim", "platform", "list", "--json"],
                         capture_output=True, text=True, cwd=root, check=True)
    import json

    names = {p["name"] for p in json.loads(out.stdout)["platforms"]}
    assert REQUIRED <= names
    out = subprocess.run([sys.executable, "-m", "rtsim", "platform", "show", "jetson-nano-2gb"],
                         capture_output=True, text=True, cwd=root, check=True)
    assert "accelerators.gpu.peak_gops" in out.stdout and "datasheet" in out.stdout
    assert "no provenance" not in out.stdout


def test_platform_show_lists_settings_that_are_not_numbers():
    from rtsim.platform import load_platform, platform_settings

    settings = platform_settings(load_platform("x86-dev-live"))
    assert settings["scheduler.runqueues"] == ("per_core", True)
    assert settings["scheduler.wakeup"] == ("cfs", False)
    assert "accelerators.edgetpu.kind" in platform_settings(load_platform("rpi4b-coral"))
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, "-m", "rtsim", "platform", "show", "x86-dev-live"],
                         capture_output=True, text=True, cwd=root, check=True)
    line = next(x for x in out.stdout.splitlines() if "scheduler.runqueues" in x)
    assert "per_core" in line and "derived" in line
    assert "scheduler.wakeup " not in out.stdout  # at its default
