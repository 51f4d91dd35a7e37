"""Sweeps that survive their parent being killed: the lock belongs to the parent alone and
records it, workers die with it, SIGTERM is handled like Ctrl-C, a killed worker costs no
episode."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import strict_json

from mjslip import data

pytestmark = pytest.mark.slow  # fault injection: processes killed mid-sweep

COMMAND = [sys.executable, "-m", "mjslip.cli", "sweep", "straight", "--set", "duration_s=4",
           "--speeds", "40,50,60,70,80,90", "--workers", "2", "--quiet"]


def episodes_ok(out: Path) -> list[str]:
    try:
        manifest = strict_json((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return []
    return [e["id"] for e in manifest["episodes"] if e["status"] == "ok"]


def start_and_wait_for_one(out: Path) -> subprocess.Popen:
    proc = subprocess.Popen(COMMAND + ["--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and not episodes_ok(out):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    return proc


def test_a_sweep_whose_parent_was_killed_resumes_at_once(tmp_path):
    out = tmp_path / "sweep"
    proc = start_and_wait_for_one(out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    time.sleep(0.5)  # the workers' parent-death signal
    assert (out / ".lock").read_text().strip() == str(proc.pid)  # its owner was recorded
    again = subprocess.run(COMMAND + ["--out", str(out)], capture_output=True, text=True,
                           timeout=600)
    assert again.returncode == 0, again.stderr
    assert f"took over the lock of sweep pid {proc.pid}, which is gone" in again.stderr
    ids = episodes_ok(out)
    assert len(ids) == 6 == len(set(ids))
    table = data.load(out, columns=["t_s"])  # every file checked against its checksum
    assert sorted(set(table.column("episode").to_pylist())) == sorted(ids)
    assert sorted(p.stem for p in (out / "episodes").iterdir()) == sorted(ids)


def test_sigterm_keeps_the_finished_episodes_and_exits_143(tmp_path):
    out = tmp_path / "sweep"
    proc = start_and_wait_for_one(out)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert "interrupted" in err
    done = episodes_ok(out)
    assert 1 <= len(done) <= 6
    again = subprocess.run(COMMAND + ["--out", str(out)], capture_output=True, text=True,
                           timeout=600)
    assert again.returncode == 0 and len(episodes_ok(out)) == 6


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def test_a_killed_worker_costs_no_episode(tmp_path):
    out = tmp_path / "sweep"
    proc = start_and_wait_for_one(out)
    workers = children(proc.pid)
    assert workers, "no worker process found"
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert "6 ok" in err and "0 errors" in err
    # The pool rebuilt after the death ends its other workers with SIGTERM: they end (they
    # once ran the parent's inherited handler instead, said "interrupted" and the sweep hung).
    assert "interrupted" not in err
    ids = episodes_ok(out)
    assert len(ids) == 6 == len(set(ids))
