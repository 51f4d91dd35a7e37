"""Atomic writes: a file or a directory appears whole under its name, or not at all.

``write(target, fill)`` creates a hidden temporary beside the target (a
file, or with ``directory=True`` a directory), calls ``fill(temporary)``,
makes it durable unless told not to (fsync of the file, or of every file in
the directory; a run directory that is cheap to redo skips it) and renames
it onto the target, then fsyncs the parent directory. If
``fill`` raises, the temporary is removed and the target is untouched. A
temporary's name carries its process id (``.NAME.PID.XXXXXXXX.tmp``, then
``suffix`` for a writer that goes by the extension, e.g. ``.mp4``): one
left by a process that was killed is removed by the next write into the
same directory (``remove_stale``).
Every file and directory mjslip writes (run directories, sweep episode
files and manifest, model directories, reports, figures, videos) is written
by this one function.

``check_out_dir`` and ``check_writable`` refuse a destination that cannot be
written before anything is computed for it.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Callable

from mjslip.errors import UserError


def _umask_mode(path: Path, directory: bool) -> None:
    """mkstemp/mkdtemp create 0600/0700 entries; give ours what open()/mkdir() would."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, (0o777 if directory else 0o666) & ~umask)


def fsync(path: str | Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0))
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot fsync a directory
    finally:
        os.close(fd)


_TEMP = re.compile(r"^\..*\.(\d+)\.[a-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")


def remove_stale(directory: Path) -> list[Path]:
    """Remove the temporaries in ``directory`` whose writing process is gone; returns them."""
    removed = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        match = _TEMP.match(entry.name)
        if match is None or is_alive(int(match.group(1))):
            continue
        path = Path(entry.path)
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
        removed.append(path)
    return removed


def is_alive(pid: int) -> bool:
    """Whether a process with this id exists."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def write(target: str | Path, fill: Callable[[Path], None], directory: bool = False,
          durable: bool = True, suffix: str = "", replace: bool = False) -> Path:
    """Fill a temporary beside ``target`` and rename it into place (see the module doc).

    For a directory target, an existing empty directory is replaced, and with ``replace``
    one that is not (renamed aside, the new one renamed in, then the old removed); the
    caller checks beforehand that it may be.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(target.parent)
    prefix = f".{target.name}.{os.getpid()}."
    if directory:
        tmp = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=target.parent))
    else:
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=".tmp" + suffix, dir=target.parent)
        os.close(fd)
        tmp = Path(name)
    try:
        _umask_mode(tmp, directory)
        fill(tmp)
        if durable:
            for path in (sorted(p for p in tmp.rglob("*") if p.is_file()) if directory
                         else [tmp]):
                fsync(path)
        old = None
        if directory and target.exists():
            if replace:  # a temporary's name: a process killed here leaves it stale
                old = Path(tempfile.mkdtemp(prefix=prefix, suffix=".tmp", dir=target.parent))
                os.replace(target, old)
            else:
                target.rmdir()  # empty: checked by the caller
        os.replace(tmp, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        if directory:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise
    if durable:
        fsync(target.parent, directory=True)
    return target


def write_figure(target: str | Path, fig, dpi: int) -> Path:
    """A matplotlib figure as a PNG file, atomically (``write``)."""
    return write(target, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))


def check_out_dir(out_dir) -> None:
    """Refuse an --out that is empty text, exists and is not empty, or cannot be created (a
    probe directory is made and removed in its nearest existing ancestor, before anything is
    simulated)."""
    if str(out_dir).strip() == "":
        raise UserError("--out '': an empty path; name a directory (or leave --out out for "
                        "the default under runs/)")
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise UserError(f"--out {out_dir}: exists and is not an empty directory; "
                        "choose a new directory (nothing is overwritten)")
    ancestor = out_dir.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"--out {out_dir}: {ancestor} is a file, so the directory cannot be "
                        "created")
    check_writable(ancestor, f"--out {out_dir}")


def check_writable(directory: Path, what: str) -> None:
    """Refuse a directory nothing can be written in (a probe directory made and removed),
    before anything is simulated; ``what`` names the option in the message."""
    try:
        probe = tempfile.mkdtemp(prefix=".mjslip-probe.", dir=directory)
    except OSError as exc:
        raise UserError(f"{what}: cannot write in {directory} ({exc.strerror})") from None
    shutil.rmtree(probe, ignore_errors=True)
