"""``mjslip sweep``: a grid of episodes, one Parquet file each, and a manifest.

    mjslip sweep SCENARIO... --speeds 60,80,100 --mu 0.6,0.8,1.0 [--seeds 0,1]
                 [--set KEY=VALUE ...] --out DIR [--workers N] [--quiet] [--json]

The grid is every scenario x speed x mu x seed (``--set`` applies to all of
them; ``--speeds``/``--mu`` default to each scenario's own value; ``--seeds``
takes a list and ranges, ``0,3,10-19``, default 0). Every grid point is
loaded and validated before anything runs: a bad argument anywhere in the
grid is one line on stderr and exit status 2, with nothing written.

An episode is ``scenario.load(name, speed_kmh, mu, sets)``, then
``run.simulate(scenario, seed)`` with its default controller, scored with
``run.summary(...)["metrics"]``. It writes ``DIR/episodes/<id>.parquet``
(the columns of ``Episode.as_dict()``; the resolved scenario in the file's
``mjslip`` schema metadata) to a temporary name, fsyncs it and renames it
into place. ``<id>`` is ``<scenario>_v<speed>_mu<mu>_s<seed>``, with an
8-hex-digit suffix when ``--set`` is used or the scenario is a TOML path
(a hash of the sets and the file's absolute path), so that sweeps with
different overrides can share a directory.

``DIR/manifest.json`` lists every episode (see ``mjslip.data.manifest``) and
is rewritten atomically (temporary file, fsync, ``os.replace``) by the
parent process after each finished episode, so an interrupted sweep loses
no finished episode. It is written one episode per line; the rewrite is
proportional to the number of episodes, which is fine up to some ten
thousand episodes.

Resuming: running again with the same DIR skips every grid point whose entry
is "ok", whose file exists with the manifest's SHA-256 and whose resolved
scenario is unchanged (``config_sha256``; an edited scenario file is rerun
and its entry replaced). Everything else is run: missing or changed files,
and episodes that errored before (they are deterministic and usually fail
the same way again, but cheaply, since a diverging run stops early). A
different grid on the same DIR adds its points and keeps the old ones.

An episode that raises ``SimulationDiverged`` or ``UserError`` inside the
simulation (e.g. a car that leaves the road) is recorded with status
"error" and its message, and the sweep goes on; other exceptions are bugs
and stop the sweep (finished episodes are kept). ``wall_time_s`` is the
episode's whole time in its process (load, simulate, score, write).

``--workers N`` runs episodes in N processes (``fork`` start method on
Linux, ``spawn`` elsewhere); the parent alone writes the manifest, and
holds only the small per-episode results: each worker streams its episode
to disk before returning. Seeds make episodes deterministic: serial and
parallel sweeps give identical tables. Ctrl-C starts nothing new, lets the
running episodes finish and be recorded, and exits with status 130 (a
second Ctrl-C abandons the running ones); rerun the same command to resume. A lock file (``DIR/.lock``) refuses a second
sweep writing the same directory at the same time.

Exit status 0 when the sweep completed, whatever the episodes' statuses
(stderr ends with "N ok, M errors" for this grid); 2 for bad arguments;
130 when interrupted. ``--json`` prints a summary object on stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from mjslip.errors import SimulationDiverged, UserError

EPISODES_DIR = "episodes"
LOCK_FILE = ".lock"
EXIT_INTERRUPTED = 130


# --- the grid ---------------------------------------------------------------------------

def _items(flag: str, text: str) -> list[str]:
    items = [s.strip() for s in text.split(",")]
    if not text.strip() or any(not s for s in items):
        raise UserError(f"{flag} {text!r}: empty item; expected a comma-separated list, "
                        "e.g. 60,80,100")
    return items


def parse_floats(flag: str, text: str) -> list[float]:
    """'60,80,100' -> [60.0, 80.0, 100.0] (duplicates dropped, order kept)."""
    values = []
    for item in _items(flag, text):
        try:
            value = float(item)
        except ValueError:
            raise UserError(f"{flag} {text!r}: {item!r} is not a number; expected a "
                            "comma-separated list of numbers, e.g. 60,80,100") from None
        if not math.isfinite(value):
            raise UserError(f"{flag} {text!r}: {item!r} is not a finite number")
        if value not in values:
            values.append(value)
    return values


def parse_seeds(flag: str, text: str) -> list[int]:
    """'0,1,5-7' -> [0, 1, 5, 6, 7]: non-negative integers and inclusive ranges."""
    values: list[int] = []
    for item in _items(flag, text):
        low, sep, high = item.partition("-")
        try:
            span = range(int(low), int(high) + 1) if sep else [int(item)]
        except ValueError:
            raise UserError(f"{flag} {text!r}: {item!r} is not a non-negative integer or a "
                            "range A-B; expected e.g. 0,1,5-9") from None
        if sep and not span:
            raise UserError(f"{flag} {text!r}: empty range {item!r}")
        values += [s for s in span if s not in values]
    return values


def _number_text(x: float) -> str:
    """Shortest exact text of a grid value: 60.0 -> '60', 0.85 -> '0.85'."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-." else "-" for c in name) or "scenario"


@dataclasses.dataclass(frozen=True)
class GridPoint:
    """One episode of the grid, resolved and validated."""

    scenario: str
    """As given on the command line: a registered name or a TOML path."""
    name: str
    source: str
    speed_kmh: float
    mu: float
    seed: int
    sets: tuple[str, ...]
    config_sha256: str
    """SHA-256 of the resolved scenario (without its source path)."""

    @property
    def id(self) -> str:
        base = (f"{_safe(self.name)}_v{_number_text(self.speed_kmh)}"
                f"_mu{_number_text(self.mu)}_s{self.seed}")
        extra = {}
        if self.sets:
            extra["sets"] = list(self.sets)
        if not _is_registered(self.scenario):
            extra["source"] = str(Path(self.source).resolve())
        if extra:
            base += "_" + hashlib.sha256(json.dumps(extra, sort_keys=True).encode()).hexdigest()[:8]
        return base

    @property
    def file(self) -> str:
        return f"{EPISODES_DIR}/{self.id}.parquet"

    def job(self, out_dir: Path) -> dict:
        return {"scenario": self.scenario, "speed_kmh": self.speed_kmh, "mu": self.mu,
                "seed": self.seed, "sets": list(self.sets), "path": str(out_dir / self.file),
                "id": self.id}


def _is_registered(arg: str) -> bool:
    # The same rule as scenario.load: an existing *.toml path wins over a name.
    path = Path(arg)
    return not (path.suffix == ".toml" and path.exists())


def _config_sha256(sc) -> str:
    config = sc.as_dict()
    config.pop("source", None)
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def plan(scenarios: list[str], speeds: list[float] | None, mus: list[float] | None,
         seeds: list[int], sets: list[str] | tuple[str, ...] = ()) -> list[GridPoint]:
    """Load and validate every grid point (raises UserError at the first bad one).

    ``speeds``/``mus`` None: each scenario's own value.
    """
    from mjslip import scenario as scenario_mod
    if not scenarios:
        raise UserError("sweep: no scenario given")
    if any(s < 0 for s in seeds):
        raise UserError(f"--seeds: {min(seeds)} is negative; allowed: integers >= 0")
    points: dict[str, GridPoint] = {}
    for name in dict.fromkeys(scenarios):
        for speed, mu in itertools.product(speeds or [None], mus or [None]):
            sc = scenario_mod.load(name, speed_kmh=speed, mu=mu, sets=list(sets))
            digest = _config_sha256(sc)
            for seed in seeds:
                point = GridPoint(name, sc.name, sc.source, float(sc.speed_kmh),
                                  float(sc.road.mu), int(seed), tuple(sets), digest)
                points.setdefault(point.id, point)
    return list(points.values())


# --- one episode (runs in a worker process) ---------------------------------------------

def _umask_mode(path: str | Path) -> None:
    """mkstemp creates 0600 files; give ours the permissions open() would."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def _fsync(path: str | Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0))
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot fsync a directory
    finally:
        os.close(fd)


def run_episode(job: dict) -> dict:
    """Simulate one grid point and write its file; returns the manifest fields it sets.

    The episode table lives only inside this call: it is written to a
    temporary file beside the target, fsynced and renamed into place.
    """
    from mjslip import logs, run, scenario as scenario_mod
    from mjslip.data import sha256_file
    start = time.perf_counter()
    controller = _default_controller()
    try:
        sc = scenario_mod.load(job["scenario"], speed_kmh=job["speed_kmh"], mu=job["mu"],
                               sets=job["sets"])
        episode, car = run.simulate(sc, job["seed"])
        info = run.summary(sc, episode, car, job["seed"], controller)
    except (SimulationDiverged, UserError) as exc:
        return {"status": "error", "error": str(exc), "error_type": type(exc).__name__,
                "metrics": None, "sha256": None, "ticks": None, "sim_time_s": None,
                "wall_time_s": time.perf_counter() - start}
    path = Path(job["path"])
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
    os.close(fd)
    try:
        _umask_mode(tmp)
        metadata = {"episode": job["id"], "scenario": sc.name, "source": sc.source,
                    "seed": job["seed"], "speed_kmh": sc.speed_kmh, "mu": sc.road.mu,
                    "sets": job["sets"], "controller": controller, "parameters": sc.as_dict()}
        logs.write_parquet(Path(tmp), episode.as_dict(),
                           json.loads(json.dumps(metadata, default=str)))
        _fsync(tmp)
        digest = sha256_file(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return {"status": "ok", "error": None, "error_type": None, "metrics": info["metrics"],
            "sha256": digest, "ticks": info["ticks"], "sim_time_s": info["sim_time_s"],
            "wall_time_s": time.perf_counter() - start}


def _default_controller() -> str | None:
    """The controller ``run.simulate`` uses by default (the sweep does not choose one)."""
    import inspect
    from mjslip import run
    parameter = inspect.signature(run.simulate).parameters.get("controller")
    return None if parameter is None else parameter.default


def _ignore_sigint() -> None:
    # Workers leave Ctrl-C to the parent, which lets running episodes finish.
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --- the manifest -----------------------------------------------------------------------

class Manifest:
    """The parent's copy of ``manifest.json``; ``save()`` rewrites it atomically."""

    def __init__(self, out_dir: Path, entries: list[dict]):
        self.out_dir = out_dir
        self.entries = {e["id"]: e for e in entries}
        self._lines = {}  # id -> serialised entry: only changed entries are re-serialised

    @classmethod
    def open(cls, out_dir: Path) -> "Manifest":
        from mjslip.data import MANIFEST, manifest
        if (out_dir / MANIFEST).exists():
            return cls(out_dir, manifest(out_dir)["episodes"])
        return cls(out_dir, [])

    def set(self, entry: dict) -> None:
        self.entries[entry["id"]] = entry
        self._lines.pop(entry["id"], None)

    def _line(self, key: str) -> str:
        if key not in self._lines:
            self._lines[key] = json.dumps(self.entries[key], allow_nan=False,
                                          default=_jsonable)
        return self._lines[key]

    def save(self) -> None:
        from mjslip.data import MANIFEST, MANIFEST_FORMAT

        def order(entry):
            p = entry["parameters"]
            return (entry["scenario"], entry.get("source") or "", json.dumps(p["sets"]),
                    p["speed_kmh"], p["mu"], p["seed"], entry["id"])

        keys = [e["id"] for e in sorted(self.entries.values(), key=order)]
        text = (f'{{"format": {json.dumps(MANIFEST_FORMAT)}, "episodes": [\n'
                + ",\n".join(self._line(k) for k in keys) + "\n]}\n")
        fd, tmp = tempfile.mkstemp(dir=self.out_dir, prefix=".manifest.", suffix=".tmp")
        try:
            _umask_mode(tmp)
            with os.fdopen(fd, "w") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.out_dir / MANIFEST)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _fsync(self.out_dir, directory=True)


def _jsonable(x):
    from mjslip.logs import _jsonable as convert
    return convert(x)


def _finite(x):
    """Metrics with NaN or infinity become None, so the manifest stays strict JSON."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, (str, bytes)):  # numpy scalars
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _entry(point: GridPoint, result: dict) -> dict:
    ok = result["status"] == "ok"
    return {
        "id": point.id, "scenario": point.name, "source": point.source,
        "parameters": {"speed_kmh": point.speed_kmh, "mu": point.mu, "seed": point.seed,
                       "sets": list(point.sets)},
        "status": result["status"], "error": result["error"],
        "error_type": result["error_type"], "metrics": _finite(result["metrics"]),
        "file": point.file if ok else None, "sha256": result["sha256"],
        "config_sha256": point.config_sha256, "ticks": result["ticks"],
        "wall_time_s": result["wall_time_s"], "sim_time_s": result["sim_time_s"],
    }


def _is_done(out_dir: Path, point: GridPoint, entry: dict | None) -> tuple[bool, str | None]:
    """(skip it?, why it is rerun despite an "ok" entry)."""
    from mjslip.data import sha256_file
    if entry is None or entry.get("status") != "ok":
        return False, None
    if entry.get("config_sha256") != point.config_sha256:
        return False, "its scenario changed since it was run"
    path = out_dir / (entry.get("file") or point.file)
    if not path.is_file():
        return False, f"{path} is missing"
    if sha256_file(path) != entry.get("sha256"):
        return False, f"{path} does not match its checksum"
    return True, None


# --- the sweep --------------------------------------------------------------------------

def _prepare_out_dir(out_dir: Path) -> None:
    from mjslip.data import MANIFEST
    if out_dir.exists():
        if not out_dir.is_dir():
            raise UserError(f"--out {out_dir}: exists and is not a directory")
        if not (out_dir / MANIFEST).exists() and any(out_dir.iterdir()):
            raise UserError(f"--out {out_dir}: exists, is not empty and has no {MANIFEST}; "
                            "choose a new directory or an earlier sweep's directory")
    (out_dir / EPISODES_DIR).mkdir(parents=True, exist_ok=True)


def _lock(out_dir: Path):
    import fcntl
    f = open(out_dir / LOCK_FILE, "a")
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise UserError(f"--out {out_dir}: another sweep is writing this directory") from None
    return f


def _remove_stale_temporaries(out_dir: Path) -> None:
    # Left by a sweep that was killed mid-write; safe to remove under the lock.
    for tmp in itertools.chain(out_dir.glob(".manifest.*.tmp"),
                               (out_dir / EPISODES_DIR).glob(".*.tmp")):
        tmp.unlink(missing_ok=True)


class _Progress:
    def __init__(self, total: int, enabled: bool, echo: bool):
        self.echo = echo
        self.bar = None
        if enabled and total:
            from tqdm import tqdm

            class Bar(tqdm):
                monitor_interval = 0  # no monitor thread: workers may be forked later

            self.bar = Bar(total=total, unit="ep", desc="sweep", file=sys.stderr,
                           dynamic_ncols=True)

    def note(self, line: str) -> None:
        if not self.echo:
            return
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr)

    def update(self, errors: int) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(f"{errors} errors", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _on_ctrl_c(stop: list[bool]):
    """Install the sweep's SIGINT handler; returns a function that restores the previous one.

    First Ctrl-C: set ``stop`` (nothing new starts; running episodes finish
    and are recorded). Second: KeyboardInterrupt, as usual.
    """
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        if stop[0]:
            raise KeyboardInterrupt
        stop[0] = True
        try:  # printed even with --quiet: it answers the user's key press
            print("\nmjslip sweep: interrupted: finishing the running episodes "
                  "(Ctrl-C again to abandon them)", file=sys.stderr)
        except RuntimeError:  # a reentrant write to stderr
            pass

    previous = signal.signal(signal.SIGINT, handler)
    return lambda: signal.signal(signal.SIGINT, previous if previous is not None
                                 else signal.default_int_handler)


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
                  stop: list[bool]) -> None:
    """At most ``workers`` episodes in flight; the parent records each as it finishes.

    The workers ignore SIGINT: the parent's handler (see ``_on_ctrl_c``)
    sets ``stop`` on the first Ctrl-C, after which nothing new is submitted
    and the running episodes finish and are recorded; a second Ctrl-C
    raises KeyboardInterrupt here, and the workers are terminated.
    """
    import concurrent.futures as cf
    import multiprocessing
    method = _start_method()
    if method == "fork":
        import mjslip.run  # noqa: F401  (imported once here, inherited by every worker)
    context = multiprocessing.get_context(method)
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                  initializer=_ignore_sigint)
    queue = iter(todo)
    running: dict = {}

    def submit() -> None:
        while not stop[0] and len(running) < workers:
            point = next(queue, None)
            if point is None:
                return
            running[pool.submit(run_episode, point.job(out_dir))] = point

    try:
        submit()
        while running:
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for future in done:
                record(running.pop(future), future.result())
            submit()
    except BaseException:
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def sweep(out_dir: str | Path, points: list[GridPoint], workers: int = 1,
          progress: bool = True, echo: bool = True) -> dict:
    """Run the grid points not already done in ``out_dir``; returns the summary.

    ``progress``: a tqdm bar on stderr (only if stderr is a terminal);
    ``echo``: one stderr line per episode error or rerun file.
    """
    out_dir = Path(out_dir)
    if workers < 1:
        raise UserError(f"--workers {workers}: allowed: 1 or more")
    _prepare_out_dir(out_dir)
    lock = _lock(out_dir)
    started = time.perf_counter()
    stop, counts = [False], {"ran": 0, "errors": 0}
    try:
        _remove_stale_temporaries(out_dir)
        manifest = Manifest.open(out_dir)
        manifest.save()  # marks the directory as a sweep from the start
        todo, skipped = [], 0
        show = _Progress(0, False, echo)
        for point in points:
            done, why = _is_done(out_dir, point, manifest.entries.get(point.id))
            if done:
                skipped += 1
                continue
            if why:
                show.note(f"{point.id}: rerunning: {why}")
            todo.append(point)
        show = _Progress(len(todo), progress and sys.stderr.isatty(), echo)

        def record(point: GridPoint, result: dict) -> None:
            if result["status"] != "ok":
                counts["errors"] += 1
                (out_dir / point.file).unlink(missing_ok=True)  # no stale file left
                show.note(f"{point.id}: {result['error_type']}: {result['error']}")
            manifest.set(_entry(point, result))
            manifest.save()
            counts["ran"] += 1
            show.update(counts["errors"])

        restore = _on_ctrl_c(stop)
        try:
            if workers > 1 and len(todo) > 1:
                _run_parallel(todo, out_dir, min(workers, len(todo)), record, stop)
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
        "ran": counts["ran"],
        "skipped": skipped,
        "not_run": len(todo) - counts["ran"],
        "interrupted": stop[0],
        "manifest_episodes": len(manifest.entries),
        "wall_time_s": time.perf_counter() - started,
        "failed": [{"id": e["id"], "error": e["error"]} for e in grid if e["status"] != "ok"],
    }


# --- CLI --------------------------------------------------------------------------------

def cmd_sweep(args) -> int:
    speeds = parse_floats("--speeds", args.speeds) if args.speeds is not None else None
    mus = parse_floats("--mu", args.mu) if args.mu is not None else None
    seeds = parse_seeds("--seeds", args.seeds)
    if args.workers < 1:
        raise UserError(f"--workers {args.workers}: allowed: 1 or more")
    points = plan(args.scenarios, speeds, mus, seeds, args.set)
    try:
        summary = sweep(args.out, points, workers=args.workers, progress=not args.quiet,
                        echo=not args.quiet)
    except KeyboardInterrupt:
        print(f"mjslip sweep: interrupted; the finished episodes are kept in "
              f"{Path(args.out) / 'manifest.json'}: rerun the same command to resume",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    line = (f"mjslip sweep: {summary['ok']} ok, {summary['errors']} errors "
            f"({summary['ran']} run, {summary['skipped']} already done) in {args.out}")
    if summary["interrupted"]:
        line += (f"; interrupted with {summary['not_run']} not run: rerun the same command "
                 "to resume")
    print(line, file=sys.stderr)
    if args.json:
        print(json.dumps(summary, indent=2))
    return EXIT_INTERRUPTED if summary["interrupted"] else 0


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sweep", help="run a grid of episodes (scenario x speed x mu x seed) into one directory",
        description="Run every scenario x speed x mu x seed; one Parquet file per episode "
                    "and DIR/manifest.json. Rerunning with the same --out resumes.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                   help="registered name or path of a TOML file")
    p.add_argument("--speeds", metavar="KMH,...",
                   help="comma-separated speeds, km/h (default: each scenario's own)")
    p.add_argument("--mu", metavar="MU,...",
                   help="comma-separated road friction coefficients (default: the scenario's)")
    p.add_argument("--seeds", default="0", metavar="N,...",
                   help="comma-separated seeds or ranges A-B (default 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field for the whole grid (dotted key)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="sweep directory: new, empty, or an earlier sweep's (resumes)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="episodes run in N processes (default 1)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar and no per-episode lines (the summary line stays)")
    p.add_argument("--json", action="store_true", help="print a summary object on stdout")
    p.set_defaults(func=cmd_sweep)
    return p
