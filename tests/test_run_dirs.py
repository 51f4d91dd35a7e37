"""Runs stay in their directory (issue 12, item 4): a killed run's temporary is removed by
the next run in the same parent, default names do not collide, names and destinations that
would write elsewhere, or nowhere, are refused before anything is simulated."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from mjslip.cli import main


def test_a_killed_runs_temporary_is_removed_by_the_next_run(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "mjslip.cli", "run", "straight", "--set",
                             "duration_s=20", "--out", str(tmp_path / "first")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    stale = []
    while time.time() < deadline and not stale and proc.poll() is None:
        stale = [p for p in tmp_path.iterdir() if p.name.startswith(".first.")]
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    if not stale:
        pytest.fail("the run finished before its temporary directory was seen")
    assert stale[0].exists() and not (tmp_path / "first").exists()
    assert main(["run", "straight", "--set", "duration_s=0.5", "--no-plots", "--out",
                 str(tmp_path / "second")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["second"]


def test_two_runs_in_the_same_second_get_their_own_directories(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert main(["run", "straight", "--set", "duration_s=0.2", "--no-plots"]) == 0
    runs = sorted((tmp_path / "runs").iterdir())
    assert len(runs) == 2 and all((r / "summary.json").exists() for r in runs)


@pytest.mark.parametrize("args, message", [
    (["--set", 'name="../../evil"'], "name='../../evil'; allowed: letters, digits"),
    (["--set", 'name="a/b"'], "name='a/b'; allowed"),
    (["--out", ""], "--out '': an empty path"),
    (["--out", "/proc/mjslip/x"], "cannot write in /proc"),
])
def test_names_and_destinations_that_escape_or_fail_are_refused_first(args, message, tmp_path,
                                                                      monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "straight", *args]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.rglob("*"))  # nothing written anywhere under the working directory
    assert not (tmp_path.parent.parent / "evil").exists()


def test_an_empty_sweep_directory_name_is_refused(capsys):
    assert main(["sweep", "straight", "--out", ""]) == 2
    assert "--out '': an empty path" in capsys.readouterr().err
