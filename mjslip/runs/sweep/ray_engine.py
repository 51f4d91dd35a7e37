"""The Ray engine of ``mjslip sweep --engine ray``: the grid's episodes as Ray tasks.

Same grid, manifest, episode files, resume, repair and failure semantics as
the local engine (``executor``); only who simulates differs:

- the episodes go out in small batches, one Ray task each (``batch_size``);
  a task simulates its episodes and returns each one's manifest fields and
  file bytes (``episode.simulate_episode``); the driver (this process) writes
  every file and the manifest, so the Ray workers need no shared file system
  and the files are byte for byte the local engine's;
- a worker lost mid-task (killed process, lost node) is Ray's to retry: each
  task is retried once (``max_retries=1``); a batch that dies twice records
  its episodes with the error ``WorkerDied`` and the sweep goes on;
- the first Ctrl-C or SIGTERM submits nothing new and waits for the tasks in
  flight (their episodes are recorded); a second cancels them.

Without an address a local Ray instance is started on this machine's cores
(``--workers``) and bound to the loopback interface only: Ray's single-machine
mode (``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, which makes its node address
127.0.0.1) is switched on for it, so no Ray server listens on a public
interface; it is shut down when the sweep ends. With ``--address`` the sweep
joins that cluster (``ray start --head`` there; mjslip installed on every
node) and leaves it running.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from mjslip.errors import UserError

EXTRA = "pip install 'mjslip[ray]'"
TASK_RETRIES = 1


def import_ray():
    """The ``ray`` module, or a UserError naming the optional extra."""
    try:
        import ray
    except ImportError:
        raise UserError(f"--engine ray: Ray is not installed; it is an optional extra: {EXTRA}"
                        ) from None
    return ray


def start(workers: int, address: str | None):
    """Connect to Ray (a loopback-only local instance without ``address``); returns (ray,
    whether this call started it, start-up seconds)."""
    if address is None:
        _loopback_only()
    ray = import_ray()
    if ray.is_initialized():
        return ray, False, 0.0
    began = time.perf_counter()
    if address is None:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                 configure_logging=False)
    else:
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise UserError(f"--address {address}: cannot join the Ray cluster ({exc})") from None
    return ray, True, time.perf_counter() - began


@contextlib.contextmanager
def session(engine: str, workers: int, address: str | None):
    """One Ray connection for several sweeps (an experiment's): the sweeps inside reuse it
    instead of each starting its own; nothing for the local engine."""
    if engine != "ray":
        yield
        return
    ray, started_here, _ = start(workers, address)
    try:
        yield
    finally:
        if started_here:
            ray.shutdown()


def _loopback_only() -> None:
    # Ray turns 127.0.0.1 into the machine's address unless it runs in its single-machine
    # mode; the servers it starts read the variable, this process reads the constant (read
    # when Ray is first imported, so set here as well if it already was).
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import sys
    constants = sys.modules.get("ray._private.ray_constants")
    if constants is not None:
        constants.ENABLE_RAY_CLUSTER = False


def _import_episode() -> int:
    import mjslip.runs.sweep.episode  # noqa: F401  (what every task needs)
    return os.getpid()


def warm_up(ray, workers: int) -> int:
    """Start ``workers`` Ray worker processes and import mjslip's episode code in each (a
    worker's first task otherwise pays it); returns how many distinct processes answered."""
    remote = ray.remote(num_cpus=1)(_import_episode)
    return len(set(ray.get([remote.remote() for _ in range(workers)])))


def batch_size(episodes: int, slots: int) -> int:
    """Small batches, at least four per slot, so the load stays even and little is lost with
    a worker; at most 8 episodes each."""
    return max(1, min(8, episodes // (4 * max(slots, 1))))


def _run_batch(jobs: list[dict]) -> list[tuple[dict, bytes | None]]:
    from mjslip.runs.sweep.episode import simulate_episode
    return [simulate_episode(job) for job in jobs]


def run(todo: list, out_dir: Path, workers: int, record, stop: list, address: str | None,
        died) -> dict:
    """Run ``todo`` (grid points) as Ray tasks; ``record(point, result)`` each finished
    episode (after its file is written), ``died(point)`` the result of one whose task died
    twice. Returns ``{"startup_s": ...}``."""
    from mjslip.runs.sweep.episode import write_episode_file
    ray, started_here, startup_s = start(workers, address)
    try:
        slots = max(1, int(ray.cluster_resources().get("CPU", workers)))
        remote = ray.remote(num_cpus=1, max_retries=TASK_RETRIES)(_run_batch)
        size = batch_size(len(todo), slots)
        batches = [todo[i:i + size] for i in range(0, len(todo), size)]
        running: dict = {}

        def submit() -> None:
            while not stop[0] and batches and len(running) < 2 * slots:
                batch = batches.pop(0)
                running[remote.remote([p.job(out_dir) for p in batch])] = batch

        try:
            submit()
            while running:
                ready, _ = ray.wait(list(running), num_returns=1)
                for ref in ready:
                    batch = running.pop(ref)
                    try:
                        results = ray.get(ref)
                    except (ray.exceptions.WorkerCrashedError,
                            ray.exceptions.NodeDiedError,
                            ray.exceptions.LocalRayletDiedError):
                        for point in batch:
                            record(point, died(point))
                        continue
                    for point, (result, payload) in zip(batch, results):
                        if payload is not None:
                            write_episode_file(out_dir / point.file, payload)
                        record(point, result)
                submit()
        except BaseException:
            for ref in running:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started_here:
            ray.shutdown()
    return {"startup_s": startup_s}
