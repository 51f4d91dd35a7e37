"""Episode identity covers every parameter: vehicle, noise, controller and
estimator are grid axes of ``mjslip sweep``, each value its own episode id, so a resume never
confuses two episodes."""

from __future__ import annotations


import numpy as np
import pyarrow.parquet as pq
import pytest

from mjslip import cli, data
from mjslip.runs import logs
from mjslip.runs.sweep.grid import MAX_GRID_EPISODES, grid_points
from mjslip.errors import UserError

from support import strict_json

SHORT = ["straight", "--speeds", "60", "--set", "duration_s=1"]
# pid needs slip estimates: without an estimator it runs its default, default, and the
# entry says so.
COMBOS = {(v, n, c, x) for v in ("seed000", "bmw320i") for n in ("default", "none")
          for c, x in (("driver", None), ("driver", "oracle"), ("pid", "default"),
                       ("pid", "oracle"))}
AXES = ["--vehicles", "seed000,bmw320i", "--noise", "default,none", "--controllers",
        "driver,pid", "--estimators", "none,oracle"]


def sweep(capsys, *args: str) -> tuple[int, str]:
    code = cli.main(["sweep", *args, "--quiet"])
    return code, capsys.readouterr().err


@pytest.fixture(scope="module")
def axes_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("identity") / "axes"
    assert cli.main(["sweep", *SHORT, *AXES, "--out", str(out), "--quiet"]) == 0
    return out


def test_each_combination_of_the_axes_is_its_own_episode(axes_sweep):
    episodes = strict_json((axes_sweep / "manifest.json").read_text())["episodes"]
    assert len(episodes) == 16 == len({e["id"] for e in episodes})
    combos = {(e["parameters"]["vehicle"], e["parameters"]["noise"],
               e["parameters"]["controller"], e["parameters"]["estimator"])
              for e in episodes}
    assert combos == COMBOS
    for e in episodes:
        # the episode file ran what its entry says
        meta = logs.parquet_metadata(axes_sweep / e["file"])
        assert meta["parameters"]["vehicle"] == e["parameters"]["vehicle"]
        assert meta["parameters"]["sim"]["noise"] == e["parameters"]["noise"]
        assert meta["controller"]["name"] == e["parameters"]["controller"]
        assert (meta["estimator"] or {}).get("name") == e["parameters"]["estimator"]


def test_the_axes_change_what_is_simulated(axes_sweep):
    by = {(e["parameters"]["vehicle"], e["parameters"]["noise"], e["parameters"]["controller"],
           e["parameters"]["estimator"]): axes_sweep / e["file"]
          for e in data.manifest(axes_sweep)["episodes"]}

    def column(key, name):
        return pq.read_table(by[key]).column(name).to_numpy()

    base = ("seed000", "default", "driver", None)
    # without noise the IMU reads the truth's lateral acceleration (to rounding)
    quiet = ("seed000", "none", "driver", None)
    assert np.abs(column(quiet, "imu_ay_mps2") - column(quiet, "ay_mps2")).max() < 1e-12
    assert np.abs(column(base, "imu_ay_mps2") - column(base, "ay_mps2")).max() > 0.05
    # another car: another wheel radius, so other wheel speeds at the same road speed
    assert not np.allclose(column(base, "omega_fl_radps"),
                           column(("bmw320i", "default", "driver", None),
                                  "omega_fl_radps"))
    # the estimator's output is logged only where one ran
    assert "beta_hat_rad" in pq.read_schema(by[("seed000", "default", "driver", "oracle")]).names
    assert "beta_hat_rad" not in pq.read_schema(by[base]).names


def test_data_load_names_the_axes_per_row(axes_sweep):
    table = data.load(axes_sweep, columns=["t_s"])
    assert table.column_names[:9] == list(data.META_COLUMNS)
    rows = table.select(["vehicle", "noise", "controller", "estimator"]).to_pylist()
    assert {tuple(r.values()) for r in rows} == COMBOS


def test_a_resume_of_one_slice_of_the_axes_runs_nothing(axes_sweep, capsys):
    code, err = sweep(capsys, *SHORT, "--vehicle", "bmw320i", "--noise", "none",
                      "--controller", "pid", "--estimator", "oracle", "--out", str(axes_sweep))
    assert code == 0 and "(0 run, 1 already done)" in err, err
    # --set vehicle=NAME names the same episode as --vehicles NAME
    code, err = sweep(capsys, *SHORT, "--set", "vehicle=bmw320i", "--out", str(axes_sweep))
    assert code == 0 and "(0 run, 1 already done)" in err, err
    # an axis value that is the scenario's own names the episode without the axis
    code, err = sweep(capsys, *SHORT, "--noise", "default", "--vehicles", "seed000",
                      "--out", str(axes_sweep))
    assert code == 0 and "(0 run, 1 already done)" in err, err
    code, err = sweep(capsys, *SHORT, "--out", str(axes_sweep))
    assert code == 0 and "(0 run, 1 already done)" in err, err


def test_one_field_set_twice_is_refused(tmp_path, capsys):
    code, err = sweep(capsys, *SHORT, "--set", "vehicle=bmw320i", "--vehicles", "seed000",
                      "--out", str(tmp_path / "s"))
    assert code == 2 and "--vehicles and --set vehicle=... both set 'vehicle'" in err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("flag, value, fragment", [
    ("--vehicles", "seed000,nosuch", "'nosuch'"),
    ("--noise", "default,loud", "'loud'"),
    ("--controllers", "driver,nosuch", "'nosuch'"),
    ("--estimators", "nosuch", "'nosuch'"),
    ("--controllers", "driver,,pid", "empty item"),
])
def test_an_unknown_axis_value_is_refused_before_anything_runs(tmp_path, capsys, flag, value,
                                                               fragment):
    code, err = sweep(capsys, *SHORT, flag, value, "--out", str(tmp_path / "s"))
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "s").exists()


def test_the_axes_count_toward_the_grid_maximum():
    seeds = list(range(10_000))
    speeds = [float(v) for v in range(40, 140, 10)]  # 10 x 10 000 = the maximum
    assert len(seeds) * len(speeds) == MAX_GRID_EPISODES
    with pytest.raises(UserError, match=r"200000 episodes; allowed: at most 100000"):
        grid_points(["straight"], speeds, None, seeds, vehicles=["seed000", "bmw320i"])
