"""``mjslip sweep --engine ray``: a local Ray instance on loopback only gives the
local engine's files byte for byte, survives a killed Ray worker with every episode once,
and without Ray installed is a one-line error naming the extra."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from support import strict_json

from mjslip import cli, data

pytestmark = pytest.mark.slow  # Ray: a local instance and its workers

GRID = ["straight", "--speeds", "40,50,60,70", "--seeds", "0,1", "--set", "duration_s=1"]


def entries(out: Path) -> dict[str, dict]:
    return {e["id"]: {k: v for k, v in e.items() if k != "wall_time_s"}
            for e in strict_json((out / "manifest.json").read_text())["episodes"]}


def test_ray_gives_the_local_engines_files_byte_for_byte(tmp_path, capsys):
    local, remote = tmp_path / "local", tmp_path / "ray"
    assert cli.main(["sweep", *GRID, "--out", str(local), "--workers", "2", "--quiet"]) == 0
    assert cli.main(["sweep", *GRID, "--out", str(remote), "--workers", "2", "--quiet",
                     "--engine", "ray"]) == 0
    capsys.readouterr()
    files = sorted(p.name for p in (local / "episodes").iterdir())
    assert len(files) == 8 and files == sorted(p.name for p in (remote / "episodes").iterdir())
    for name in files:
        assert (local / "episodes" / name).read_bytes() == (remote / "episodes" / name
                                                            ).read_bytes(), name
    assert entries(local) == entries(remote)
    # the same resume: the local engine finds nothing left to do in the Ray sweep's directory
    assert cli.main(["sweep", *GRID, "--out", str(remote), "--quiet"]) == 0
    assert "(0 run, 8 already done)" in capsys.readouterr().err


def _listening() -> set[tuple[str, int]]:
    """(address hex, port) of every TCP socket in LISTEN state, IPv4 and IPv6."""
    found = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            address, port = fields[1].split(":")
            if fields[3] == "0A":
                found.add((address, int(port, 16)))
    return found


# 127.0.0.1, ::1 and ::ffff:127.0.0.1 as /proc/net/tcp{,6} write them
LOOPBACK = {"0100007F", "00000000000000000000000001000000", "0000000000000000FFFF00000100007F"}


def test_the_local_ray_instance_listens_on_loopback_only():
    from mjslip.runs.sweep import ray_engine
    before = _listening()
    ray, started, startup_s = ray_engine.start(2, None)
    try:
        assert started and startup_s > 0
        assert ray.util.get_node_ip_address() == "127.0.0.1"
        new = _listening() - before
        assert new, "Ray started no server?"
        assert {a for a, _ in new} <= LOOPBACK, new
    finally:
        ray.shutdown()


def _ray_task_workers() -> list[int]:
    pids = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            text = cmdline.read_bytes().decode(errors="replace")
        except OSError:
            continue
        if text.startswith("ray::_run_batch"):
            pids.append(int(cmdline.parent.name))
    return pids


def test_a_killed_ray_worker_costs_no_episode(tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "mjslip.cli", "sweep", "straight",
                             "--speeds", "40,50,60,70,80,90", "--set", "duration_s=3",
                             "--workers", "2", "--engine", "ray", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline, killed = time.time() + 300, None
    while time.time() < deadline and killed is None:
        assert proc.poll() is None, proc.communicate()
        workers = _ray_task_workers()
        if workers:
            time.sleep(0.5)  # into its episode
            os.kill(workers[0], signal.SIGKILL)
            killed = workers[0]
        time.sleep(0.05)
    assert killed is not None
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert "6 ok" in err and "0 errors" in err, err
    ids = [e["id"] for e in strict_json((out / "manifest.json").read_text())["episodes"]]
    assert len(ids) == 6 == len(set(ids))
    table = data.load(out, columns=["t_s"])  # every file matches its checksum
    assert sorted(set(table.column("episode").to_pylist())) == sorted(ids)


def test_without_ray_installed_the_engine_is_one_line_naming_the_extra(tmp_path, capsys,
                                                                       monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    out = tmp_path / "s"
    assert cli.main(["sweep", "straight", "--out", str(out), "--engine", "ray"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["mjslip: error: --engine ray: Ray is not installed; it is an optional "
                   "extra: pip install 'mjslip[ray]'"]
    assert not out.exists()


def test_address_without_the_ray_engine_is_refused(tmp_path, capsys):
    assert cli.main(["sweep", "straight", "--out", str(tmp_path / "s"), "--address",
                     "127.0.0.1:6379"]) == 2
    assert "--address: only with --engine ray" in capsys.readouterr().err
