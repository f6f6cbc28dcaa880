"""Output folders: results written beside a user's files, never over them (issue 25).

A folder this project writes into records what it wrote in ``.hyforce-files.json``
(``{"format": 1, "files": {"summary.json": "run", "sub/x.png": "slide", ...}}``: relative
POSIX paths and the verb that wrote each). A file is *ours* when that record lists it; a
study's ``journal.jsonl`` also names itself (its first line is the journal's header), so a
journal of an earlier version still resumes. The rules:

* a folder holding anything that is not ours is refused before any work (``InputError`` on
  the verb's ``out`` field, exit 2, naming up to three of the entries) unless ``force``; with
  ``force`` the results are written beside them;
* a file that is not ours is never replaced or deleted, ``force`` or not (refused, naming it);
  a single result FILE the user names (``compare --out F``) may replace theirs with ``force``;
* the file system's root, the home folder and the current folder's ancestors (``..``) are
  refused as result folders, by name; ``.`` is a folder like any other;
* results are staged in a hidden folder inside the target (``.hyforce-stage.PID.*``; a
  killed writer's stage is removed by the next write) and moved into place file by file
  (``os.replace`` within one file system: each file whole, no copy), the ``.json`` files
  last; an error while staging removes the stage and leaves every file in the folder as it
  was (a folder this call created is removed again).

Two processes writing into one folder at once may each lose the other's entry of the record
(it is rewritten whole): the files stay, and are then refused as not ours by a later write.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from ..errors import InputError, OutputError
from .results import _output_error, _umask, atomic_write_text, check_output

__all__ = ["MANIFEST", "claim", "claim_file", "ours", "record", "writing"]

MANIFEST = ".hyforce-files.json"  #: the record of what this project wrote in a folder
_OWN_PREFIX = ".hyforce-"  #: the manifest, stages and probes: this project's own entries
JOURNAL_NAMES = ("journal.jsonl",)  #: files that identify themselves (a study's journal)


def ours(folder: str | Path) -> dict[str, str]:
    """The record of ``folder``: relative path -> the verb that wrote it (empty if none, or
    unreadable: then nothing in the folder counts as ours)."""
    p = Path(folder) / MANIFEST
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        files = doc.get("files", {}) if isinstance(doc, dict) else {}
        return {str(k): str(v) for k, v in files.items()} if isinstance(files, dict) else {}
    except (OSError, ValueError):
        return {}


def _is_journal(path: Path) -> bool:
    """A study journal of this project (any version): its first line is the header."""
    try:
        with open(path, "rb") as f:
            head = json.loads(f.readline() or b"{}")
    except (OSError, ValueError):
        return False
    return isinstance(head, dict) and head.get("type") == "header" and "fingerprint" in head


def _is_ours(folder: Path, rel: str, record: dict[str, str]) -> bool:
    return rel in record or (rel in JOURNAL_NAMES and _is_journal(folder / rel))


def _foreign(folder: Path, record: dict[str, str], sub: str = "") -> list[str]:
    """Entries under ``folder/sub`` not written by this project (folders end in ``/``). A
    subfolder is walked when the record lists files under it, or when it has a record of
    its own (a result folder inside, e.g. ``results/run1``); otherwise it is one foreign
    entry (not walked)."""
    found: list[str] = []
    try:
        entries = sorted(os.scandir(folder / sub if sub else folder), key=lambda e: e.name)
    except OSError:
        return found
    for e in entries:
        rel = f"{sub}{e.name}"
        if not sub and e.name.startswith(_OWN_PREFIX):
            continue
        if e.is_dir(follow_symlinks=False):
            if any(k.startswith(rel + "/") for k in record):
                found += _foreign(folder, record, rel + "/")
            elif (Path(e.path) / MANIFEST).is_file():
                found += [f"{rel}/{n}" for n in _foreign(Path(e.path), ours(e.path))]
            else:
                found.append(rel + "/")
        elif not _is_ours(folder, rel, record):
            found.append(rel)
    return found


def _listed(names: list[str]) -> str:
    more = f" and {len(names) - 3} more" if len(names) > 3 else ""
    return ", ".join(names[:3]) + more


def _refuse_special(folder: Path, field: str) -> None:
    """The root, the home folder and the current folder's ancestors are no result folders."""
    try:
        real, cwd = folder.resolve(), Path.cwd().resolve()
    except OSError:
        return
    home = Path(os.path.expanduser("~")).resolve()
    what = ("the file system's root" if real == real.parent else
            "your home folder" if real == home else
            "an ancestor of the current folder" if real in cwd.parents else None)
    if what is not None:
        raise InputError(field, f"{folder} is {what}: give a folder for the results "
                                f"(e.g. {folder / 'results'})")


def claim(folder: str | Path, field: str, *, force: bool = False, need_bytes: float = 0.0,
          names: Iterable[str] = ()) -> Path:
    """Before any work: ``folder`` may receive results (see the module docstring; also
    ``results.check_output``: writable, room for ``need_bytes``); ``names``: the files the
    verb will write there, none of which may be another's (refused even with ``force``).
    Nothing is created."""
    folder = Path(folder)
    _refuse_special(folder, field)
    check_output(folder, field, inside=True, need_bytes=need_bytes)
    if folder.is_dir():
        rec = ours(folder)
        _refuse_clash(folder, field, [n for n in names if (folder / n).exists()], rec)
        foreign = [] if force else _foreign(folder, rec)
        if foreign:
            raise InputError(field, f"{folder} holds files hyforce did not write "
                                    f"({_listed(foreign)}): choose another folder, or pass "
                                    "force=True to write beside them")
    return folder


def _refuse_clash(folder: Path, field: str, existing: list[str], rec: dict[str, str]) -> None:
    clash = [n for n in existing if not _is_ours(folder, n, rec)]
    if clash:
        raise InputError(field, f"{folder / clash[0]} was not written by hyforce: move it away "
                                "to write the results here (never replaced, even with force=True)")


def claim_file(path: str | Path, field: str, *, force: bool = False) -> Path:
    """Before any work: a single result FILE may be written at ``path``: not a folder, its
    folder writable, and an existing file there ours, or replaced only with ``force``."""
    path = Path(path)
    check_output(path, field, folder=False)
    if path.is_file() and not force and not _is_ours(path.parent, path.name, ours(path.parent)):
        raise InputError(field, f"{path} exists and was not written by hyforce: choose another "
                                "name, or pass force=True to replace it")
    return path


def record(folder: str | Path, names: Iterable[str], verb: str) -> None:
    """Add ``names`` (relative to ``folder``) to its record, as written by ``verb``."""
    folder = Path(folder)
    rec = ours(folder)
    new = {str(n): verb for n in names}
    if all(rec.get(k) == v for k, v in new.items()) and (folder / MANIFEST).is_file():
        return
    rec.update(new)
    doc = {"format": 1, "note": "files written by hyforce-mj here (it replaces only these)",
           "files": dict(sorted(rec.items()))}
    atomic_write_text(folder / MANIFEST, json.dumps(doc, indent=1) + "\n")


def _staged(stage: Path) -> list[str]:
    """The files written in ``stage``, the ``.json`` ones (summaries, metadata) last."""
    names = [p.relative_to(stage).as_posix() for p in stage.rglob("*") if not p.is_dir()]
    return sorted(names, key=lambda n: (n.endswith(".json"), n))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _remove_stale_stages(folder: Path) -> None:
    """Stages left by a killed writer (its pid gone): ours, removed."""
    for p in folder.glob(f"{_OWN_PREFIX}stage.*.tmp"):
        pid = p.name.split(".")[2]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)


@contextlib.contextmanager
def writing(folder: str | Path, field: str, verb: str, *, force: bool = False
            ) -> Iterator[Path]:
    """Write results into ``folder``: yields a hidden stage folder inside it to write them in
    (subfolders allowed); on success each staged file replaces its namesake (only if ours) and
    is recorded. ``claim``'s refusals apply first. An OS error is an ``OutputError`` naming the
    file; the stage is removed and ``folder`` left as it was."""
    folder = Path(folder)
    claim(folder, field, force=force)
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _remove_stale_stages(folder)
        stage = Path(tempfile.mkdtemp(dir=folder, prefix=f"{_OWN_PREFIX}stage.{os.getpid()}.",
                                      suffix=".tmp"))
        os.chmod(stage, 0o777 & ~_umask())  # mkdtemp's 0700 -> what mkdir would give
    except OSError as e:
        raise _output_error(e, folder) from e
    try:
        yield stage
        names = _staged(stage)
        _refuse_clash(folder, field, [n for n in names if (folder / n).exists()], ours(folder))
        record(folder, names, verb)
        for n in names:
            (folder / n).parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / n, folder / n)
    except BaseException as e:
        shutil.rmtree(stage, ignore_errors=True)
        if created:
            with contextlib.suppress(OSError):
                if not any(p.name != MANIFEST for p in folder.iterdir()):
                    (folder / MANIFEST).unlink(missing_ok=True)
                    folder.rmdir()
        if isinstance(e, OSError):
            raise _output_error(e, folder) from e
        raise
    shutil.rmtree(stage, ignore_errors=True)


def write_file_text(path: str | Path, text: str, field: str, verb: str, *,
                    force: bool = False) -> Path:
    """One result FILE, written whole (``results.atomic_write_text``) after ``claim_file``,
    and recorded in its folder."""
    path = claim_file(path, field, force=force)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(str(path.parent), e.strerror or str(e)) from e
    atomic_write_text(path, text)
    record(path.parent, [path.name], verb)
    return path
