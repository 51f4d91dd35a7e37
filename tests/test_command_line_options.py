"""The options every command shares: one list syntax (comma lists, integer ranges A-B), a
bad value refused in one exact line on stderr with exit status 2 before anything runs, and
the --json output of each command strict JSON.

Every command runs in this process (``mjslip.cli.main``); the parsed values are read from
the parser itself (``build_parser``), compared with the lists the documented syntax names.
"""

from __future__ import annotations

import pytest

from mjslip import cli

from support import run_cli, strict_json


def parsed(*argv: str):
    return cli.build_parser().parse_args(list(argv))


def one_error_line(capsys, *argv: str) -> str:
    """The one line a refused command prints on stderr (exit 2, nothing on stdout)."""
    code, out, err = run_cli(capsys, *argv)
    assert code == 2 and out == "", (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# --- the list syntax ---------------------------------------------------------------------

SWEEP = ("sweep", "straight", "--out", "unused")


@pytest.mark.parametrize("text, seeds", [
    ("0-2", [0, 1, 2]), ("0", [0]), ("3,1-4,2", [3, 1, 2, 4]), ("5-5", [5]),
    ("0,1,0", [0, 1]), (" 7 , 8 ", [7, 8]),
])
def test_a_seed_list_takes_commas_and_ranges(text, seeds):
    assert parsed(*SWEEP, "--seeds", text).seeds == seeds


def test_number_lists_are_comma_lists_in_every_command():
    assert parsed(*SWEEP, "--speeds", "50,55,60").speeds == [50.0, 55.0, 60.0]
    assert parsed(*SWEEP, "--mu", "0.6,0.8").mu == [0.6, 0.8]
    evaluated = parsed("controller", "eval", "pid", "straight", "--mu", "0.3,1",
                       "--speed", "60,80", "--seeds", "0-1")
    assert (evaluated.mu, evaluated.speed, evaluated.seeds) == ([0.3, 1.0], [60.0, 80.0], [0, 1])
    assert parsed("experiment", "sideslip-protocol", "--out", "x", "--seeds", "1-3").seeds == [
        1, 2, 3]
    assert parsed(*SWEEP).seeds == [0] and parsed(*SWEEP).speeds is None


def test_name_lists_are_comma_lists_and_repeating_an_option_adds_to_it():
    args = parsed(*SWEEP, "--controllers", "driver,pid", "--vehicles", "seed000",
                  "--vehicle", "bmw320i", "--estimators", "none,oracle", "--noise", "none")
    assert args.controllers == ["driver", "pid"]
    assert args.vehicles == ["seed000", "bmw320i"]
    assert args.estimators == ["none", "oracle"] and args.noise == ["none"]
    assert parsed("verdicts", "--scenario", "straight,turns-90", "--scenario",
                  "slalom-18m").scenario == ["straight", "turns-90", "slalom-18m"]
    assert parsed("verdicts").scenario == []
    assert parsed("controller", "identify", "narma-l2", "s", "--out", "o",
                  "--loops", "braking").loops == ["braking"]
    assert parsed("controller", "identify", "narma-l2", "s", "--out", "o").loops == [
        "traction", "braking"]
    assert parsed("estimator", "eval", "kinematic", "s", "--scenarios", "a,b").scenarios == [
        "a", "b"]


def test_limit_takes_the_comma_list_and_still_the_several_words_the_readme_once_used():
    for argv in (["--mu", "0.6,1.0", "--vehicle", "seed000,bmw320i"],
                 ["--mu", "0.6", "1.0", "--vehicle", "seed000", "bmw320i"],
                 ["--mu", "0.6", "--mu", "1.0", "--vehicle", "seed000,bmw320i"]):
        args = parsed("limit", "double-lane-change", *argv)
        assert args.mu == [0.6, 1.0] and args.vehicle == ["seed000", "bmw320i"], argv
    assert parsed("limit", "double-lane-change").mu == [1.0]


def test_the_help_states_the_list_syntax(capsys):
    with pytest.raises(SystemExit) as done:
        cli.main(["--help"])
    assert done.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "comma list (--speeds 50,55,60, --mu 0.6,0.8)" in text
    assert "ranges A-B too (--seeds 0-2 is 0,1,2)" in text


# --- one line, exit 2 --------------------------------------------------------------------

EXACT = [
    (["controller", "eval", "pid", "straight", "--mu", "abc"],
     "--mu: 'abc' is not a number"),
    (["run", "straight", "--speed", "fast"], "--speed: 'fast' is not a number"),
    (["run", "straight", "--mu", "inf"], "--mu: 'inf' is not a finite number"),
    (["run", "straight", "--seed", "1.5"], "--seed: '1.5' is not an integer"),
    (["run", "straight", "--seed", "-2"], "--seed: -2 is negative; allowed: integers >= 0"),
    ([*SWEEP, "--seeds", "2-0"], "--seeds: '2-0' is an empty range; expected A-B with A <= B"),
    ([*SWEEP, "--seeds", "a-b"], "--seeds: 'a-b' is not an integer or a range A-B (e.g. 0-2)"),
    ([*SWEEP, "--seeds", "0,-1"], "--seeds: -1 is negative; allowed: integers >= 0"),
    ([*SWEEP, "--seeds", "0-20000"],
     "--seeds: '0-20000' names more than 10000 seeds; allowed: at most 10000"),
    ([*SWEEP, "--speeds", "60,,80"],
     "--speeds: empty item in '60,,80'; expected a comma list, e.g. 60,80,100"),
    ([*SWEEP, "--mu", "0.8,wet"], "--mu: 'wet' is not a number"),
    ([*SWEEP, "--workers", "0"], "--workers: 0 is below 1; allowed: integers >= 1"),
    ([*SWEEP, "--engine", "spark"], "--engine: 'spark' is not allowed; allowed: local, ray"),
    (["limit", "slalom-18m", "--mu", "0.6", "x"], "--mu: 'x' is not a number"),
    (["bench", "--repeats", "x"], "--repeats: 'x' is not an integer"),
    (["bench", "--sweep-workers", "-1"],
     "--sweep-workers: -1 is negative; allowed: integers >= 0"),
    (["estimator", "train", "mlp", "s", "--out", "m", "--hidden", "0"],
     "--hidden: 0 is below 1; allowed: integers >= 1"),
    (["controller", "identify", "narma-esc", "s", "--out", "m", "--horizon", "0"],
     "--horizon: 0 is below 1; allowed: integers >= 1"),
    (["controller", "identify", "narma-esc", "s", "--out", "m", "--horizon", "1,2"],
     "--horizon 1,2: narma-esc takes one d"),
    (["render", "straight", "--out", "x.mp4", "--fps", "0"],
     "--fps: 0 is out of range; allowed (0, inf)"),
    (["render", "straight", "--out", "x.mp4", "--camera", "side"],
     "--camera: 'side' is not allowed; allowed: chase, top"),
    (["experiment", "nosuch", "--out", "x"],
     "experiment: 'nosuch' is not allowed; allowed: sideslip-protocol, slip-control"),
    (["run"], "run: the following arguments are required: scenario"),
    (["verdicts", "--json", "--markdown"], "--markdown: not allowed with argument --json"),
    (["car", "--colour", "red"], "unrecognized arguments: --colour red"),
    (["drive"], "command: 'drive' is not allowed; allowed: run, render, view, sweep, table, "
                "export, car, scenarios, controllers, estimators, check, estimator, controller, "
                "experiment, bench, limit, fmvss126, verdicts"),
]


@pytest.mark.parametrize("argv, message", EXACT)
def test_a_bad_value_is_one_exact_line_and_exit_2(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    assert one_error_line(capsys, *argv) == f"mjslip: error: {message}"
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


NAMES = [
    (["run", "nosuch"], ["'nosuch'", "registered", "straight"]),
    (["sweep", "nosuch", "--out", "s"], ["'nosuch'", "straight"]),
    (["limit", "nosuch"], ["'nosuch'", "straight"]),
    (["verdicts", "--scenario", "nosuch"], ["--scenario 'nosuch'", "unknown scenario"]),
    (["controller", "eval", "pid", "nosuch"], ["'nosuch'", "straight"]),
    (["run", "straight", "--controller", "nosuch"], ["--controller 'nosuch'", "allowed:"]),
    (["sweep", "straight", "--controllers", "driver,nosuch", "--out", "s"], ["'nosuch'"]),
    (["limit", "slalom-18m", "--controller", "nosuch"], ["--controller 'nosuch'", "allowed:"]),
    (["fmvss126", "--controller", "nosuch"], ["--controller 'nosuch'", "allowed:"]),
    (["controller", "eval", "nosuch", "straight"], ["controller 'nosuch'", "allowed:"]),
    (["run", "straight", "--estimator", "nosuch"], ["--estimator 'nosuch'", "allowed:"]),
    (["sweep", "straight", "--estimators", "nosuch", "--out", "s"], ["'nosuch'"]),
    (["estimator", "train", "nosuch", "s", "--out", "m"], ["estimator 'nosuch'", "allowed:"]),
    (["run", "straight", "--vehicle", "nosuch"], ["'nosuch'", "bmw320i"]),
    (["car", "--vehicle", "nosuch"], ["--vehicle 'nosuch'", "allowed: bmw320i, seed000"]),
    (["check", "physics", "--vehicle", "nosuch"], ["--vehicle 'nosuch'", "allowed:"]),
    (["limit", "slalom-18m", "--vehicle", "seed000,nosuch"], ["--vehicle 'nosuch'"]),
    (["fmvss126", "--vehicle", "nosuch"], ["--vehicle 'nosuch'", "allowed:"]),
    (["sweep", "straight", "--vehicles", "nosuch", "--out", "s"], ["'nosuch'"]),
    (["controller", "identify", "narma-l2", "s", "--out", "m", "--loops", "yaw"],
     ["--loops: unknown yaw; allowed: traction, braking"]),
]


@pytest.mark.parametrize("argv, fragments", NAMES)
def test_an_unknown_name_is_one_line_and_exit_2(capsys, tmp_path, monkeypatch, argv, fragments):
    monkeypatch.chdir(tmp_path)
    line = one_error_line(capsys, *argv)
    assert line.startswith("mjslip: error: ")
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    assert list(tmp_path.iterdir()) == []


RANGES = [
    (["run", "straight", "--mu", "3"], ["road.mu=3", "(0, 2]"]),
    (["run", "straight", "--speed", "301"], ["speed_kmh=301", "[0, 300]"]),
    (["render", "straight", "--out", "x.mp4", "--mu", "0"], ["road.mu=0", "(0, 2]"]),
    (["sweep", "straight", "--mu", "1,2.5", "--out", "s"], ["road.mu=2.5", "(0, 2]"]),
    (["limit", "slalom-18m", "--mu", "0.6,9"], ["road.mu=9", "(0, 2]"]),
    (["controller", "eval", "pid", "straight", "--speed", "60,400"],
     ["speed_kmh=400", "[0, 300]"]),
    (["fmvss126", "--mu", "2.5"], ["--mu=2.5", "(0, 2]"]),
    (["fmvss126", "--speed", "0"], ["--speed=0", "(0, 300]"]),
]


@pytest.mark.parametrize("argv, fragments", RANGES)
def test_mu_and_speed_out_of_their_range_are_one_line_and_exit_2(capsys, tmp_path, monkeypatch,
                                                                 argv, fragments):
    """The scenario's ranges, checked where the scenario is loaded (naming its file), before
    any run."""
    monkeypatch.chdir(tmp_path)
    line = one_error_line(capsys, *argv)
    for fragment in fragments:
        assert fragment in line, (fragment, line)
    assert list(tmp_path.iterdir()) == []


# --- --json is strict JSON ---------------------------------------------------------------

@pytest.fixture(scope="module")
def short_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    assert cli.main(["sweep", "straight", "--speeds", "40,50", "--set", "duration_s=0.3",
                     "--out", str(out), "--quiet"]) == 0
    return out


@pytest.mark.parametrize("argv", [
    ["scenarios", "--json"], ["scenarios", "--show", "slalom-18m", "--json"],
    ["controllers", "--json"], ["estimators", "--json"], ["car", "--json"],
    ["car", "--keys", "--json"], ["car", "--provenance", "--json"],
    ["table", "{sweep}", "--format", "json"], ["table", "{sweep}", "--format", "json",
                                               "--grouped"],
    ["sweep", "straight", "--speeds", "40,50", "--set", "duration_s=0.3", "--out", "{sweep}",
     "--quiet", "--json"],
    ["sweep", "--repair", "--out", "{sweep}", "--json"],
    ["estimator", "eval", "kinematic", "{sweep}", "--json"],
    ["run", "straight", "--set", "duration_s=0.3", "--no-plots", "--out", "{tmp}/r", "--json"],
], ids=lambda a: " ".join(a[:3]))
def test_json_output_is_one_strict_json_document(argv, short_sweep, tmp_path, capsys):
    argv = [a.format(sweep=short_sweep, tmp=tmp_path) for a in argv]
    code, out, err = run_cli(capsys, *argv)
    assert code == 0, err
    assert isinstance(strict_json(out), (dict, list))


def test_scenarios_show_as_json_is_the_listing_s_parameters(capsys):
    code, out, _ = run_cli(capsys, "scenarios", "--show", "turns-90", "--json")
    assert code == 0
    shown = strict_json(out)
    code, out, _ = run_cli(capsys, "scenarios", "--json")
    [listed] = [row for row in strict_json(out) if row["name"] == "turns-90"]
    assert shown == listed["parameters"]


def test_table_csv_and_markdown_print_every_episode(short_sweep, capsys):
    code, out, _ = run_cli(capsys, "table", short_sweep, "--format", "csv")
    assert code == 0
    header, *rows = out.splitlines()
    assert header.startswith('"episode"') and len(rows) == 2 and out.endswith("\n")
    code, out, _ = run_cli(capsys, "table", short_sweep)
    assert code == 0 and sum("straight_v" in line for line in out.splitlines()) == 2


def test_a_list_option_given_twice_adds_to_its_list():
    assert parsed(*SWEEP, "--seeds", "0-1", "--seeds", "1,4").seeds == [0, 1, 4]
    assert parsed(*SWEEP, "--speeds", "50", "--speeds", "60,50").speeds == [50.0, 60.0]
    assert parsed("experiment", "slip-control", "--out", "x").seeds is None
