"""Every JSON the command line writes is strict JSON: a missing number is null, never a bare
NaN or Infinity, which strict parsers (and JSON itself) reject.

Each command is run in this process and its stdout, and every ``*.json`` file it wrote, is
parsed with ``support.strict_json``. The longer commands (check physics, limit, the
experiments) are parsed the same way in their own test files.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mjslip import jsonio

from support import run_cli, strict_json


def files(directory: Path) -> list[Path]:
    return sorted(Path(directory).rglob("*.json"))


def test_the_writer_turns_every_non_finite_number_into_null():
    import numpy as np
    text = jsonio.dumps({"a": float("nan"), "b": [1.0, float("inf"), -float("inf")],
                         "c": np.float64("nan"), "d": np.array([0.5, np.nan]),
                         "e": (np.int64(3), np.float32(2.5)), "f": {"g": None}})
    assert strict_json(text) == {"a": None, "b": [1.0, None, None], "c": None,
                                 "d": [0.5, None], "e": [3, 2.5], "f": {"g": None}}
    with pytest.raises(TypeError):
        jsonio.dumps({"x": object()})


def test_a_run_that_keeps_control_writes_null_for_its_loss_time(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, err = run_cli(capsys, "run", "straight", "--set", "duration_s=1",
                                "--no-plots", "--out", out, "--json")
    assert code == 0, err
    printed = strict_json(stdout)
    assert printed["lost_control"] is False and printed["lost_control_t_s"] is None
    assert printed["metrics"]["lost_control_t_s"] is None
    for path in files(out):
        strict_json(path.read_text())


def test_a_sweep_its_manifest_and_its_table(tmp_path, capsys):
    out = tmp_path / "sweep"
    code, stdout, err = run_cli(capsys, "sweep", "straight", "--mu", "0.6,1.0", "--set",
                                "duration_s=1", "--out", out, "--workers", "1", "--json")
    assert code == 0, err
    strict_json(stdout)
    assert [p.name for p in files(out)] == ["manifest.json"]
    manifest = strict_json((out / "manifest.json").read_text())
    assert all(e["metrics"]["lost_control_t_s"] is None for e in manifest["episodes"])
    for form in ("json",):
        code, stdout, err = run_cli(capsys, "table", out, "--format", form)
        assert code == 0, err
        rows = strict_json(stdout)
        assert len(rows) == 2
    code, stdout, err = run_cli(capsys, "estimator", "eval", "kinematic", out, "--json")
    assert code == 0, err
    result = strict_json(stdout)
    assert {(r["vehicle"], r["noise"]) for r in result["episodes"]} == {("seed000", "default")}


@pytest.mark.parametrize("args", [
    ["car", "--json"], ["car", "--keys", "--json"], ["car", "--provenance", "--json"],
    ["car", "--vehicle", "bmw320i", "--json"], ["scenarios", "--json"],
    ["controllers", "--json"], ["estimators", "--json"],
], ids=lambda a: " ".join(a))
def test_the_listings(args, capsys):
    code, stdout, err = run_cli(capsys, *args)
    assert code == 0, err
    strict_json(stdout)


def test_a_controller_score_with_numbers_that_do_not_exist(capsys):
    """A drive with no braking has no stopping distance: null in the scores, not NaN."""
    code, stdout, err = run_cli(capsys, "controller", "eval", "pid", "straight-accel-low-mu",
                                "--mu", "0.3", "--seeds", "0", "--json")
    assert code == 0, err
    result = strict_json(stdout)
    assert result["runs"][0]["stopping_distance_m"] is None
    assert result["summary"][0]["stopping_distance_m"] == {"median": None, "min": None,
                                                           "max": None}
    assert math.isfinite(result["summary"][0]["slip_rms_error"]["median"])
