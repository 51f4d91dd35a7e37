"""Physically absurd cars, programmes the car cannot follow and unknown columns are refused
with the rule they break and the key to change."""

from __future__ import annotations

import pytest

from mjslip import data
from mjslip.cli import main
from mjslip.errors import UserError


@pytest.mark.parametrize("sets, message", [
    (["car.cg_to_front_axle_m=0.001", "car.cg_to_rear_axle_m=0.001"],
     "a wheelbase of 0.002 m; allowed: 1 m to the body's length 4.5 m"),
    (["car.cg_to_front_axle_m=2.8", "car.cg_to_rear_axle_m=0.2"],
     "within 20 % of the wheelbase from an axle"),
    (["car.track_m=3"], "car.track_m=3: wider than the body (1.76 m) plus 0.3 m"),
    (["car.track_m=0.8", "car.cg_height_m=1.2"], "car.cg_height_m=1.2: higher than the track"),
    (["steer.kind=step", "steer.amplitude_rad=1.2"],
     "steer.amplitude_rad=1.2 is beyond the car's steering limit 0.6 rad"),
    (["vehicle=bmw320i", "steer.kind=ramp", "steer.amplitude_rad=1.1"],
     "1.1 rad/s (a ramp's rate) is beyond the car's steering rate limit 1 rad/s"),
])
def test_an_absurd_car_or_an_unfollowable_programme_is_refused(sets, message, tmp_path, capsys):
    args = ["run", "straight", "--out", str(tmp_path / "run")]
    for item in sets:
        args += ["--set", item]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert message in err and "straight.toml" in err
    assert not (tmp_path / "run").exists()


def test_the_shipped_cars_pass_the_geometry_rules(tmp_path):
    for vehicle in ("seed000", "bmw320i"):
        assert main(["run", "straight", "--vehicle", vehicle, "--set", "duration_s=0.2",
                     "--no-plots", "--out", str(tmp_path / vehicle)]) == 0


def test_loading_an_unknown_column_names_it(tmp_path):
    assert main(["sweep", "straight", "--set", "duration_s=0.2", "--out", str(tmp_path / "s"),
                 "--quiet"]) == 0
    with pytest.raises(UserError, match=r"no log column 'nosuch'; it has \d+ columns"):
        data.load(tmp_path / "s", columns=["nosuch"])


@pytest.mark.parametrize("args, message", [
    (["render", "slalom-18m", "--out", "/proc/x.mp4"],
     "--out /proc/x.mp4: cannot write in /proc"),
    (["sweep", "straight", "--out", "/proc/x/y"], "--out /proc/x/y: cannot create it"),
    (["limit", "slalom-18m", "--mu", "9"], "road.mu=9.0: out of range, allowed (0, 2]"),
    (["run", "s-road-traffic", "--set", "traffic.3.speed_kmh=50"],
     "--set traffic.3.speed_kmh: traffic is a list of 3 tables; index it with 0 to 2"),
    (["run", "split-mu-braking", "--set", "road.patches.0.mu=0.5"],
     "the scenario has no road.patches list to index"),
    (["run", "slalom-18m", "--set", "duration_s.x=1"], "--set duration_s.x: duration_s is not "
                                                        "a table"),
])
def test_a_bad_destination_or_key_is_one_line_before_anything_runs(args, message, capsys):
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mjslip: error: ") and captured.out == ""
    assert message in lines[0]


def test_set_indexes_a_list_of_tables():
    from mjslip.protocols import scenario
    own = scenario.load("s-road-traffic")
    changed = scenario.load("s-road-traffic", sets=["traffic.1.speed_kmh=33"])
    assert changed.traffic[1].speed_kmh == 33 != own.traffic[1].speed_kmh
    assert changed.traffic[0] == own.traffic[0] and changed.traffic[2] == own.traffic[2]
