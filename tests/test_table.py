"""``mjslip table DIR`` and ``mjslip.data.table``: one row per episode with the manifest's
values, and a pivot by scenario x speed x mu."""

from __future__ import annotations

import csv
import io

import pytest

from mjslip import cli, data
from support import NARROW_TOML, strict_json



@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("table")
    (root / "narrow.toml").write_text(NARROW_TOML)
    out = root / "sweep"
    assert cli.main(["sweep", "straight", "--speeds", "60,80", "--mu", "0.8,1.0", "--seeds",
                     "0,1", "--set", "duration_s=1", "--out", str(out), "--quiet"]) == 0
    assert cli.main(["sweep", str(root / "narrow.toml"), "--out", str(out), "--quiet"]) == 0
    return out


def manifest_entries(out):
    return {e["id"]: e for e in strict_json((out / "manifest.json").read_text())["episodes"]}


def test_one_row_per_episode_with_the_manifest_values(sweep_dir):
    entries = manifest_entries(sweep_dir)
    rows = {r["episode"]: r for r in data.table(sweep_dir).to_pylist()}
    assert rows.keys() == entries.keys() and len(rows) == 9
    for key, e in entries.items():
        r = rows[key]
        assert (r["scenario"], r["speed_kmh"], r["mu"], r["seed"]) == (
            e["scenario"], e["parameters"]["speed_kmh"], e["parameters"]["mu"],
            e["parameters"]["seed"])
        assert (r["status"], r["error"], r["lost_control"]) == (
            e["status"], e["error"], e["lost_control"])
        for name, value in (e["metrics"] or {}).items():
            if name != "lost_control":
                assert r[name] == value, (key, name)
    failed = [r for r in rows.values() if r["status"] == "error"]
    assert len(failed) == 1 and "road" in failed[0]["error"]
    assert failed[0]["peak_ay_mps2"] is None  # no metrics for a failed episode


def test_the_pivot_counts_and_medians_by_hand(sweep_dir, capsys):
    entries = list(manifest_entries(sweep_dir).values())
    assert cli.main(["table", str(sweep_dir), "--format", "json", "--grouped", "--pivot",
                     "peak_ay_mps2"]) == 0
    groups = strict_json(capsys.readouterr().out)
    assert len(groups) == 5  # straight: 2 speeds x 2 mu; narrow: one point
    for g in groups:
        members = [e for e in entries if e["scenario"] == g["scenario"]
                   and e["parameters"]["speed_kmh"] == g["speed_kmh"]
                   and e["parameters"]["mu"] == g["mu"]]
        ok = [e for e in members if e["status"] == "ok"]
        assert (g["episodes"], g["ok"], g["errors"]) == (len(members), len(ok),
                                                         len(members) - len(ok))
        if g["scenario"] == "straight":
            a, b = (e["metrics"]["peak_ay_mps2"] for e in ok)  # two seeds
            assert g["peak_ay_mps2_median"] == pytest.approx((a + b) / 2, rel=1e-12)
        else:
            assert g["errors"] == 1 and g["peak_ay_mps2_median"] is None


def test_markdown_prints_the_rows_and_the_pivot_across_mu(sweep_dir, capsys):
    assert cli.main(["table", str(sweep_dir)]) == 0
    out = capsys.readouterr().out
    episodes_part, pivot_part = out.split("lost control / ok episodes, by mu:")
    assert len([l for l in episodes_part.splitlines() if l.startswith("| straight_v")]) == 8
    assert "| scenario | speed_kmh | mu 0.8 | mu 1 |" in pivot_part
    assert "| straight | 60 | 0/2 | 0/2 |" in pivot_part
    assert "| narrow | 60 |  | 0/0 +1 err |" in pivot_part


def test_csv_gives_the_same_rows(sweep_dir, capsys):
    assert cli.main(["table", str(sweep_dir), "--format", "csv", "--columns",
                     "mu,seed,peak_ay_mps2"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    entries = manifest_entries(sweep_dir)
    assert len(rows) == 9 and set(rows[0]) == {"episode", "mu", "seed", "peak_ay_mps2"}
    for r in rows:
        e = entries[r["episode"]]
        assert float(r["mu"]) == e["parameters"]["mu"] and int(r["seed"]) == e["parameters"][
            "seed"]
        if e["status"] == "ok":
            assert float(r["peak_ay_mps2"]) == pytest.approx(e["metrics"]["peak_ay_mps2"],
                                                             rel=1e-12)


@pytest.mark.parametrize("args, message", [
    (["--pivot", "nosuch"], "--pivot 'nosuch': no such metric in this sweep"),
    (["--columns", "mu,nosuch"], "--columns: no column 'nosuch'"),
])
def test_unknown_names_are_one_line(sweep_dir, capsys, args, message):
    assert cli.main(["table", str(sweep_dir), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_a_directory_that_is_not_a_sweep(tmp_path, capsys):
    assert cli.main(["table", str(tmp_path)]) == 2
    assert "not a sweep directory" in capsys.readouterr().err


def test_to_pandas_names_the_optional_extra_when_pandas_is_missing(sweep_dir):
    import importlib.util
    from mjslip.errors import UserError
    table = data.table(sweep_dir)
    if importlib.util.find_spec("pandas") is None:
        with pytest.raises(UserError, match=r"pip install 'mjslip\[pandas\]'"):
            data.to_pandas(table)
    else:
        assert len(data.to_pandas(table)) == table.num_rows
