"""Result files, written whole or not at all (temporary name, then ``os.replace``).

A run folder holds ``summary.json`` (headline numbers, design, provenance),
``trajectory.csv`` (columns ``trajectory.COLUMNS``: t [s], j, x1 [mm], x2 [mm/s],
fc [N] true force, fm [N] measured force, q, u [N]), ``jumps.csv`` and the figures.
Folders are written by :mod:`hyforce_mj.io.outfolder` (beside a user's files, never over them).
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, OutputError
from ..sim.trajectory import COLUMNS
from ..versions import versions

__all__ = ["atomic_write_text", "check_output", "dumps", "naming",
           "read_trajectory", "trajectory_csv", "versions"]


def _clean(obj: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: Any) -> str:
    return json.dumps(_clean(obj), indent=2, allow_nan=False)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _reason(e: OSError) -> str:
    return e.strerror or (os.strerror(e.errno) if e.errno else str(e))


@contextlib.contextmanager
def naming(path: str | Path) -> Iterator[None]:
    """An ``OSError`` raised inside (e.g. ENOSPC from a ``write``) names ``path`` (the name
    the user sees, not the temporary one being written)."""
    try:
        yield
    except OSError as e:
        e.filename = str(path)
        raise


def check_output(target: str | Path, field: str, *, inside: bool = False,
                 need_bytes: float = 0.0, folder: bool = True) -> Path:
    """Refuse, before any work, an output ``target`` that cannot be written: a path under a
    file that is not a folder, a folder (or ancestor) that is not writable or on a read-only
    file system, or (``need_bytes`` > 0) less free space than the estimate. One line naming
    the path and the OS reason (``InputError`` on ``field``: exit 2). ``inside``: files go
    into ``target`` itself (a study's folder), else next to it (a run folder is assembled
    beside its final name; a file through a temporary one). ``folder``: ``target`` is a
    folder (an existing non-folder is refused), else a file (an existing folder is)."""
    target = Path(target)
    if target.exists() and target.is_dir() != folder:
        what = "not a folder" if folder else "a folder"
        raise InputError(field, f"{target}: exists and is {what}")
    probe = target if inside else target.parent
    probe = probe if str(probe) else Path(".")
    while not probe.exists() and probe != probe.parent:
        if probe.is_symlink():  # a dangling link
            raise InputError(field, f"cannot create {target}: {probe}: "
                                    f"{os.strerror(errno.ENOENT)} (dangling link)")
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(field, f"cannot create {target}: {probe}: {os.strerror(errno.ENOTDIR)}")
    try:
        fd, tmp = tempfile.mkstemp(dir=probe, prefix=".hyforce-probe.", suffix=".tmp")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise InputError(field, f"cannot write {target}: {probe}: {_reason(e)}") from None
    if need_bytes > 0:
        from ..sim.budget import size

        free = shutil.disk_usage(probe).free
        if need_bytes > free:
            raise InputError(field, f"{target}: would write ~{size(need_bytes)}, {probe} has "
                                    f"{size(free)} free")
    return target


def _output_error(e: OSError, target: Path) -> OutputError:
    return OutputError(str(e.filename or target), _reason(e), str(target))


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder (the file gets
    the user's umask, as a plain ``open`` would give it, not mkstemp's 0600). An OS error
    (no space left, read-only) is an ``OutputError`` naming the path; ``path`` is left as it
    was."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise _output_error(e, path) from e
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8") as f, naming(path):
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise _output_error(e, path) from e
        raise


def trajectory_csv(data: np.ndarray, header: bool = True) -> str:
    """CSV text with full float precision (``repr`` round-trips bit for bit)."""
    buf = io.StringIO()
    if header:
        buf.write(",".join(COLUMNS) + "\n")
    for row in data:
        buf.write(",".join(repr(float(v)) if i not in (1, 6) else str(int(v))
                           for i, v in enumerate(row)) + "\n")
    return buf.getvalue()


def read_trajectory(path: str | Path) -> np.ndarray:
    """Rows of a trajectory.csv as an (N, len(COLUMNS)) float array."""
    arr = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return arr
