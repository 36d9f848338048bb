"""rtsim train / evaluate end to end on a tiny benchmark, and their errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from rtsim.cli import main


def _run(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


@pytest.fixture(scope="module")
def of_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("of")
    cache = tmp_path_factory.mktemp("cache")
    cmd = [sys.executable, "-m", "rtsim", "train", "--detector", "of", "--size", "24x32", "--interpolation",
           "area", "--depth", "2", "--frames-per-run", "80", "--epochs", "1", "--threads", "1", "--scenes", "1",
           "--data-cache", str(cache), "-o", str(out / "m")]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "wrote" in res.stderr
    return out / "m", cache


def test_train_then_evaluate_json(of_model, capsys):
    model, cache = of_model
    code, out, err = _run(["evaluate", "--detector", "of", "--model", str(model), "--threads", "1",
                           "--data-cache", str(cache), "--json"], capsys)
    assert code == 0
    res = json.loads(out)
    assert set(res["auroc"]) == {"rain", "snow"}
    assert 0.0 <= res["fitness"] <= 1.0
    assert res["precision"] == "f32"
    assert set(res["auroc_kl"]) == {"rain", "snow"}       # the raw KL read one-sided, reported beside
    cal = json.loads((model / "calibration.json").read_text())
    assert set(cal) == {"f32", "qint8"}                     # training calibrated both precisions
    assert cal["f32"]["kl"] == sorted(cal["f32"]["kl"]) and len(cal["f32"]["kl"]) > 10


def test_corrupt_of_calibration_is_one_line(of_model, tmp_path, capsys):
    import shutil

    model, cache = of_model
    bad = tmp_path / "m"
    shutil.copytree(model, bad)
    (bad / "calibration.json").write_text('{"f32": {"latent": 3}}')
    code, out, err = _run(["evaluate", "--detector", "of", "--model", str(bad), "--data-cache", str(cache)], capsys)
    assert code == 2 and "calibration.json" in err and "not a of calibration" in err


def test_evaluate_with_the_wrong_detector_is_one_line(of_model, capsys):
    model, cache = of_model
    code, out, err = _run(["evaluate", "--detector", "bvae", "--model", str(model)], capsys)
    assert code == 2
    assert err.startswith("rtsim: error: ") and "not 'bvae'" in err
    assert len(err.strip().splitlines()) == 1


def test_train_rejects_size_outside_bucket(tmp_path, capsys):
    code, out, err = _run(["train", "--detector", "of", "--size", "50x60", "-o", str(tmp_path)], capsys)
    assert code == 2 and "genes.size" in err
    code, out, err = _run(["train", "--detector", "bvae", "--size", "500", "-o", str(tmp_path)], capsys)
    assert code == 2 and "outside 3..224" in err


def test_evaluate_missing_model(tmp_path, capsys):
    code, out, err = _run(["evaluate", "--detector", "bvae", "--model", str(tmp_path)], capsys)
    assert code == 2 and "config.json is missing" in err
