"""The one record mechanism (``mjslip.schema``) for what files hold: required and optional
keys, JSON objects, the round trip, and the records of a sweep's manifest and of a model
directory checked by it."""

from __future__ import annotations

import dataclasses
import json

import pytest

from mjslip import schema
from mjslip.errors import UserError
from mjslip.learning import model_dir
from mjslip.runs.sweep import manifest
from mjslip.schema import REQUIRED, field


@dataclasses.dataclass(frozen=True, kw_only=True)
class Point:
    name: str = field(REQUIRED, "a name")
    count: int | None = field(REQUIRED, "a count, or null", low=0, high=10, low_open=False)
    extra: dict = field({}, "anything")
    tags: tuple[str, ...] = field((), "tags", items=str)


@pytest.mark.parametrize("table, message", [
    ({"count": 1}, "f.json: has no 'name'"),
    ({"name": "a", "count": 11}, "f.json: count=11: out of range, allowed [0, 10]"),
    ({"name": "a", "count": 1.5}, "f.json: count=1.5 must be an integer"),
    ({"name": "a", "count": None, "extra": []}, "f.json: extra=[] must be an object"),
    ({"name": "a", "count": 1, "tag": []}, "f.json: unknown key 'tag' (did you mean 'tags'?)"),
])
def test_a_bad_record_is_one_message_naming_the_key(table, message):
    with pytest.raises(UserError) as err:
        schema.build(Point, table, where="f.json")
    assert str(err.value).startswith(message), str(err.value)


def test_a_record_round_trips_through_json_and_skips_its_defaults():
    table = {"name": "a", "count": None, "tags": ["x", "y"]}
    point = schema.build(Point, table)
    assert point == Point(name="a", count=None, tags=("x", "y"))
    assert schema.to_json(point, skip_defaults=True) == table
    assert schema.to_json(point) == {**table, "extra": {}}


# A manifest entry as a sweep of an older version wrote it: no vehicle or noise yet.
OLD_ENTRY = {
    "id": "straight_v60_mu1_s0", "scenario": "straight", "source": "scenarios/straight.toml",
    "parameters": {"speed_kmh": 60, "mu": 1.0, "seed": 0, "sets": [], "controller": "driver",
                   "estimator": None},
    "status": "ok", "error": None, "error_type": None, "lost_control": False,
    "metrics": {"rms_path_error_m": 0.01}, "file": "episodes/straight_v60_mu1_s0.parquet",
    "sha256": "0" * 64, "config_sha256": "1" * 64, "ticks": 500, "wall_time_s": 1.5,
    "sim_time_s": 5.0}


def test_an_older_manifest_entry_reads_and_writes_back_unchanged():
    assert manifest.entry_problem(OLD_ENTRY) is None
    record = schema.build(manifest.Entry, OLD_ENTRY)
    assert record.parameters.vehicle is None and record.parameters.options == ()
    assert schema.to_json(record, skip_defaults=True) == OLD_ENTRY


@pytest.mark.parametrize("change, problem", [
    (lambda e: e["parameters"].update(seed=True), "parameters.seed=True must be an integer"),
    (lambda e: e["parameters"].update(speed="60"), "unknown key 'parameters.speed'"),
    (lambda e: e.update(ticks="500"), "ticks='500' must be an integer"),
    (lambda e: e.update(file="/tmp/x.parquet"),
     "file '/tmp/x.parquet' points outside the sweep directory"),
    (lambda e: e.update(metrics=None), "has status 'ok' but no 'metrics'"),
])
def test_a_damaged_manifest_entry_names_its_key(change, problem):
    entry = json.loads(json.dumps(OLD_ENTRY))
    change(entry)
    assert manifest.entry_problem(entry).startswith(problem)


def test_a_model_record_refuses_a_key_it_does_not_know(tmp_path):
    import numpy as np
    path = model_dir.write(tmp_path / "m", {"estimator": "mlp", "inputs": ["a"],
                                            "outputs": ["b"]}, {"w": np.ones(2)})
    meta = json.loads((path / model_dir.META).read_text())
    assert meta["inputs"] == ["a"] and "units" not in meta  # defaults are not written
    meta["epochs"] = 3
    (path / model_dir.META).write_text(json.dumps(meta))
    with pytest.raises(UserError, match=r"model .*/m: model.json: unknown key 'epochs'"):
        model_dir.read(path)
    meta.pop("epochs")
    meta["inputs"] = "a"
    (path / model_dir.META).write_text(json.dumps(meta))
    with pytest.raises(UserError, match=r"model.json: inputs='a' must be a list of strings"):
        model_dir.read(path)


def test_writing_a_model_with_metadata_the_record_lacks_is_a_programming_error(tmp_path):
    import numpy as np
    with pytest.raises(ValueError, match="unknown key 'epochs'"):
        model_dir.write(tmp_path / "m", {"estimator": "mlp", "inputs": [], "outputs": [],
                                         "epochs": 3}, {"w": np.ones(1)})
    assert not (tmp_path / "m").exists()


def test_a_model_directory_is_replaced_only_when_asked_and_only_over_a_model(tmp_path):
    """Written over: refused by default; with ``replace`` the new weights are there whole and
    no temporary is left; a directory that is not a model is refused either way, untouched."""
    import numpy as np
    meta = {"estimator": "mlp", "inputs": ["a"], "outputs": ["b"]}
    path = model_dir.write(tmp_path / "m", meta, {"w": np.ones(2)})
    with pytest.raises(UserError, match="m: exists and is not an empty directory; a model"):
        model_dir.write(path, meta, {"w": np.zeros(2)})
    model_dir.write(path, meta, {"w": np.full(3, 2.0)}, replace=True)
    np.testing.assert_array_equal(model_dir.read(path)[1]["w"], [2.0, 2.0, 2.0])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]
    other = tmp_path / "notes"
    other.mkdir()
    (other / "a.txt").write_text("kept")
    with pytest.raises(UserError, match="notes: exists and is not an empty directory nor a "
                                        "model directory"):
        model_dir.write(other, meta, {"w": np.ones(2)}, replace=True)
    assert (other / "a.txt").read_text() == "kept"
