"""Running a sweep's episodes: serially or in worker processes; the parent records each.

See ``mjslip.runs.sweep`` for the behaviour (resume, errors, Ctrl-C, lock).
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from pathlib import Path

from mjslip import atomic
from mjslip.progress import bar as progress_bar, line as progress_line
from mjslip.errors import UserError
from mjslip.runs.sweep.episode import run_episode
from mjslip.runs.sweep.grid import EPISODES_DIR, GridPoint
from mjslip.runs.sweep.manifest import MANIFEST, Manifest, entry, is_done

LOCK_FILE = ".lock"


def _worker_init(lock_fd: int, parent_pid: int) -> None:
    """A worker leaves Ctrl-C to the parent (which lets running episodes finish), ends on
    SIGTERM (the parent's handler, inherited by the fork, would only set a flag: a pool
    rebuilt after a worker's death waited forever for the others to end), drops its
    inherited copy of the lock (the parent's alone holds it), and dies with the parent
    (Linux's parent-death signal): a sweep killed with SIGKILL leaves no orphans holding
    its directory."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        os.close(lock_fd)
    except OSError:
        pass
    if sys.platform.startswith("linux"):
        import ctypes
        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)


_SWEEP_LEFTOVERS = {LOCK_FILE, EPISODES_DIR}


def _prepare_out_dir(out_dir: Path, repair: bool) -> None:
    if out_dir.exists():
        if not out_dir.is_dir():
            raise UserError(f"--out {out_dir}: exists and is not a directory")
        if not (out_dir / MANIFEST).exists():
            # A sweep killed before its first manifest write leaves only these behind.
            names = {p.name for p in out_dir.iterdir() if not p.name.endswith(".tmp")}
            if not names <= _SWEEP_LEFTOVERS:
                raise UserError(f"--out {out_dir}: exists, is not empty and has no {MANIFEST}; "
                                "choose a new directory or an earlier sweep's directory")
            files = list((out_dir / EPISODES_DIR).glob("*.parquet"))
            if files and not repair:
                raise UserError(f"--out {out_dir}: has {len(files)} episode files but no "
                                f"{MANIFEST}; rebuild it from them with --repair")
    try:
        (out_dir / EPISODES_DIR).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {out_dir}: cannot create it ({exc.strerror})") from None


class _Lock:
    """The directory's lock: an flock on the sweep directory itself, held by this process
    only (deleting ``.lock`` cannot release it); ``.lock`` records the owner's pid."""

    def __init__(self, out_dir: Path):
        import fcntl
        self.out_dir = out_dir
        self.fd = os.open(out_dir, os.O_RDONLY | os.O_DIRECTORY)
        pid_file = out_dir / LOCK_FILE
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self.fd)
            owner = _read_pid(pid_file)
            raise UserError(f"--out {out_dir}: another sweep (pid {owner or 'unknown'}) is "
                            "writing this directory") from None
        previous = _read_pid(pid_file)
        if previous and previous != os.getpid() and not atomic.is_alive(previous):
            progress_line(f"mjslip sweep: took over the lock of sweep pid {previous}, which "
                          "is gone")
        atomic.write(pid_file, lambda tmp: tmp.write_text(f"{os.getpid()}\n"), durable=False)

    def fileno(self) -> int:
        return self.fd

    def close(self) -> None:
        # A finished sweep leaves no pid behind (the next one has nothing to take over).
        (self.out_dir / LOCK_FILE).unlink(missing_ok=True)
        os.close(self.fd)


def _read_pid(path: Path) -> int | None:
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _remove_stale_temporaries(out_dir: Path) -> None:
    # Left by a sweep that was killed mid-write; safe to remove under the lock.
    for tmp in itertools.chain(out_dir.glob(".manifest.*.tmp"),
                               (out_dir / EPISODES_DIR).glob(".*.tmp")):
        tmp.unlink(missing_ok=True)


class _Progress:
    """A tqdm bar on a terminal; otherwise (a log file, a pipe) one plain line per finished
    episode."""

    def __init__(self, total: int, enabled: bool, echo: bool):
        self.echo = echo
        self.bar = None
        self.lines = enabled and total and not sys.stderr.isatty()
        self.total, self.done, self.started = total, 0, time.perf_counter()
        if enabled and total and not self.lines:
            self.bar = progress_bar(total, "sweep", "ep")

    def note(self, line: str) -> None:
        if not self.echo:
            return
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        else:
            progress_line(line)

    def update(self, errors: int, what: str) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.set_postfix_str(f"{errors} errors", refresh=False)
            self.bar.update(1)
        elif self.lines:
            elapsed = time.perf_counter() - self.started
            left = elapsed / self.done * (self.total - self.done)
            progress_line(f"sweep: {self.done}/{self.total} {what} ({errors} errors; "
                          f"{elapsed:.0f} s elapsed, about {left:.0f} s left)")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _on_ctrl_c(stop: list):
    """Install the sweep's SIGINT and SIGTERM handler; returns a function that restores the
    previous ones.

    First signal: set ``stop`` to its name (nothing new starts; running episodes finish and
    are recorded). Second: KeyboardInterrupt, as usual.
    """
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        if stop[0]:
            raise KeyboardInterrupt
        stop[0] = signal.Signals(signum).name
        try:  # printed even with --quiet: it answers the user's key press
            print("\nmjslip sweep: interrupted: finishing the running episodes "
                  "(Ctrl-C again to abandon them)", file=sys.stderr)
        except RuntimeError:  # a reentrant write to stderr
            pass

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for sig, old in previous.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)
    return restore


def _start_method() -> str:
    import multiprocessing
    methods = multiprocessing.get_all_start_methods()
    return "fork" if sys.platform.startswith("linux") and "fork" in methods else "spawn"


def _run_serial(todo: list[GridPoint], out_dir: Path, record, stop: list[bool]) -> None:
    for point in todo:
        if stop[0]:
            return
        record(point, run_episode(point.job(out_dir)))


def _run_parallel(todo: list[GridPoint], out_dir: Path, workers: int, record,
                  stop: list, lock_fd: int) -> None:
    """At most ``workers`` episodes in flight; the parent records each as it finishes.

    The workers ignore SIGINT: the parent's handler (see ``_on_ctrl_c``)
    sets ``stop`` on the first Ctrl-C, after which nothing new is submitted
    and the running episodes finish and are recorded; a second Ctrl-C
    raises KeyboardInterrupt here, and the workers are terminated. A worker
    that dies costs no finished episode: the pool is rebuilt and the
    episodes that were in flight run again once (a second death is recorded
    as the episode's error, and the sweep goes on).
    """
    import collections
    import concurrent.futures as cf
    import multiprocessing
    from concurrent.futures.process import BrokenProcessPool
    context = multiprocessing.get_context(_start_method())

    def new_pool():
        return cf.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                      initializer=_worker_init,
                                      initargs=(lock_fd, os.getpid()))

    pool = new_pool()
    queue = collections.deque(todo)
    running: dict = {}
    retried: set[str] = set()

    def submit() -> None:
        nonlocal pool
        while not stop[0] and len(running) < workers and queue:
            point = queue.popleft()
            try:
                future = pool.submit(run_episode, point.job(out_dir))
            except BrokenProcessPool:
                # A worker died after this round's results were read: the episodes in flight
                # will say so (and are run again below); with none in flight, a new pool now.
                queue.appendleft(point)
                if running:
                    return
                kill(pool)
                pool = new_pool()
                continue
            running[future] = point

    def kill(old) -> None:
        for process in list((getattr(old, "_processes", None) or {}).values()):
            process.terminate()
        old.shutdown(wait=False, cancel_futures=True)

    try:
        submit()
        while running:
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            broken = []
            for future in done:
                point = running.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    broken.append(point)
                    continue
                record(point, result)
            if broken:
                # A worker died (killed, out of memory, a crash in native code): the pool is
                # gone with every episode in flight. Each is run again once, first; a second
                # death is its recorded error.
                broken += list(running.values())
                running.clear()
                kill(pool)
                pool = new_pool()
                for point in reversed(broken):
                    if point.id in retried:
                        record(point, _worker_died(point))
                    else:
                        retried.add(point.id)
                        queue.appendleft(point)
            submit()
    except BaseException:
        kill(pool)
        raise
    pool.shutdown(wait=True)


def _worker_died(point: GridPoint) -> dict:
    return {"status": "error", "error": f"{point.id}: the worker process died twice running "
                                        "it (killed, out of memory, a crash in native code or "
                                        "a lost node)",
            "error_type": "WorkerDied", "metrics": None, "sha256": None, "ticks": None,
            "sim_time_s": None, "wall_time_s": None}


def _rebuild_manifest(out_dir: Path) -> dict:
    """``repair`` under the caller's lock, its report's lines on stderr; returns the report."""
    from mjslip.runs.sweep.repair import repair, report_lines
    report = repair(out_dir)
    for line in report_lines(report):
        progress_line(f"mjslip sweep: {line}")
    return report


def repair_only(out_dir: str | Path) -> dict:
    """``mjslip sweep --repair --out DIR`` without a grid: rebuild the manifest and return
    the report (its lines printed on stderr)."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise UserError(f"--out {out_dir}: no such directory; nothing to repair")
    _prepare_out_dir(out_dir, repair=True)
    lock = _Lock(out_dir)
    try:
        _remove_stale_temporaries(out_dir)
        return _rebuild_manifest(out_dir)
    finally:
        lock.close()


ENGINES = ("local", "ray")


def sweep(out_dir: str | Path, points: list[GridPoint], workers: int = 1,
          progress: bool = True, echo: bool = True, repair: bool = False,
          engine: str = "local", address: str | None = None, on_episode=None) -> dict:
    """Run the grid points not already done in ``out_dir``; returns the summary.

    ``progress``: a tqdm bar on stderr if it is a terminal, else one line per episode;
    ``echo``: one stderr line per episode error or rerun file;
    ``repair``: first rebuild the manifest from the episode files
    (``mjslip.runs.sweep.repair``; its report is the summary's ``repair``);
    ``engine``: "local" (this machine's processes) or "ray" (``ray_engine``; ``address``
    a Ray cluster's, default a local loopback-only instance on ``workers`` cores);
    ``on_episode(point, entry)``: told of every point's manifest entry, those already done
    first, then each as it is recorded.
    """
    out_dir = Path(out_dir)
    if workers < 1:
        raise UserError(f"--workers {workers}: allowed: 1 or more")
    if engine not in ENGINES:
        raise UserError(f"--engine {engine!r}: allowed: {', '.join(ENGINES)}")
    if address is not None and engine != "ray":
        raise UserError("--address: only with --engine ray")
    if engine == "ray":
        from mjslip.runs.sweep import ray_engine
        ray_engine.import_ray()  # a missing extra fails before anything is written
    _prepare_out_dir(out_dir, repair)
    lock = _Lock(out_dir)
    started = time.perf_counter()
    stop, counts = [False], {"ran": 0, "errors": 0}
    repaired, engine_info = None, {}
    try:
        _remove_stale_temporaries(out_dir)
        if repair:
            repaired = _rebuild_manifest(out_dir)
        manifest = Manifest.open(out_dir)
        manifest.save()  # marks the directory as a sweep from the start
        todo, skipped = [], 0
        show = _Progress(0, False, echo)
        for point in points:
            done, why = is_done(out_dir, point, manifest.entries.get(point.id))
            if done:
                skipped += 1
                if on_episode is not None:
                    on_episode(point, manifest.entries[point.id])
                continue
            if why:
                show.note(f"{point.id}: rerunning: {why}")
            todo.append(point)
        show = _Progress(len(todo), progress, echo)

        def record(point: GridPoint, result: dict) -> None:
            if result["status"] != "ok":
                counts["errors"] += 1
                (out_dir / point.file).unlink(missing_ok=True)  # no stale file left
                show.note(f"{point.id}: {result['error_type']}: {result['error']}")
            manifest.set(entry(point, result))
            manifest.save()
            if on_episode is not None:
                on_episode(point, manifest.entries[point.id])
            counts["ran"] += 1
            status = result["status"]
            if status == "ok" and (result.get("metrics") or {}).get("lost_control"):
                status = "ok, lost control"
            show.update(counts["errors"], f"{point.id} {status}")

        restore = _on_ctrl_c(stop)
        try:
            if engine == "ray" and todo:
                engine_info = ray_engine.run(todo, out_dir, workers, record, stop, address,
                                             _worker_died)
            elif workers > 1 and len(todo) > 1:
                _run_parallel(todo, out_dir, min(workers, len(todo)), record, stop,
                              lock.fileno())
            else:
                _run_serial(todo, out_dir, record, stop)
        finally:
            restore()
            show.close()
    finally:
        lock.close()
    grid = [manifest.entries[p.id] for p in points if p.id in manifest.entries]
    ok = sum(e["status"] == "ok" for e in grid)
    return {
        "out_dir": str(out_dir),
        "manifest": str(out_dir / "manifest.json"),
        "grid": len(points),
        "ok": ok,
        "errors": sum(e["status"] == "error" for e in grid),
        "lost_control": sum(bool(e.get("lost_control")) for e in grid),
        "ran": counts["ran"],
        "skipped": skipped,
        "not_run": len(todo) - counts["ran"],
        "interrupted": bool(stop[0]),
        "signal": stop[0] or None,
        "manifest_episodes": len(manifest.entries),
        "wall_time_s": time.perf_counter() - started,
        "failed": [{"id": e["id"], "error": e["error"]} for e in grid if e["status"] != "ok"],
        "repair": repaired,
        "engine": engine,
        "engine_startup_s": engine_info.get("startup_s"),
    }


