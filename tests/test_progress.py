"""Progress on long jobs when stderr is not a terminal (issue 13, item 3): plain lines on
stderr, the result alone on stdout."""

from __future__ import annotations

import subprocess
import sys

import pytest
from support import strict_json

MJSLIP = [sys.executable, "-m", "mjslip.cli"]


def test_a_sweep_into_a_pipe_prints_one_line_per_episode(tmp_path):
    done = subprocess.run(MJSLIP + ["sweep", "straight", "--speeds", "40,50", "--set",
                                    "duration_s=0.5", "--out", str(tmp_path / "s")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = [l for l in done.stderr.splitlines() if l.startswith("sweep: ")]
    assert [l.split()[1] for l in lines] == ["1/2", "2/2"]
    assert "straight_v40_mu1_s0" in lines[0] and " ok " in lines[0] and "s left" in lines[0]
    assert "\r" not in done.stderr  # no terminal bar redrawn into a log


def test_quiet_keeps_only_the_summary_line(tmp_path):
    done = subprocess.run(MJSLIP + ["sweep", "straight", "--speeds", "40", "--set",
                                    "duration_s=0.5", "--out", str(tmp_path / "s"), "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0
    assert done.stderr.strip().splitlines() == [
        f"mjslip sweep: 1 ok (0 lost control), 0 errors (1 run, 0 already done) in "
        f"{tmp_path / 's'}"]


@pytest.mark.slow
def test_check_physics_reports_progress_on_stderr_and_json_alone_on_stdout():
    done = subprocess.run(MJSLIP + ["check", "physics", "--json"], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "running tyre rig checks ..." in done.stderr.splitlines()
    assert strict_json(done.stdout)["pass"] is True
