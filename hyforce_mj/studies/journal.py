"""The journal of a study: finished cases, append-only, so a killed study resumes.

``Journal``: append-only JSON-lines file. Line 1 is a header with a fingerprint (sha256 of the
resolved scenario and of every result-affecting parameter); every later line is one finished
case ``{"type": "record", "key": ..., "data": ...}``, written with one ``write`` and
``fsync``'d. On reopen a partial last line (a kill mid-write) is cut off, finished keys are
skipped; a journal with another fingerprint is **refused** (InputError naming
``<verb>.out``). ``Journal(None, ...)`` keeps the records in memory only (a study without an
output folder), with the same JSON round trip, so its results are the same.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from ..errors import InputError, OutputError

T = TypeVar("T")
JOURNAL = "journal.jsonl"


def _json(obj: Any) -> str:
    """The journal's JSON text: sorted keys, no spaces, floats by repr (NaN allowed)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def fingerprint(obj: Any) -> str:
    """sha256 of the canonical JSON of ``obj`` (:func:`_json`: sorted keys, floats by repr)."""
    return hashlib.sha256(_json(obj).encode()).hexdigest()


def encoded(fn: Callable[[T], Any], task: T) -> tuple[str, Any]:
    """``fn(task)`` as its journal text and that text read back, made where the task ran: in
    the workers, in parallel (a 200-start basin block: ~2 ms of ``dumps`` and ~1.3 ms of
    ``loads``, which the parent would otherwise spend for every worker's every task)."""
    text = _json(fn(task))
    return text, json.loads(text)


class Journal:
    """Append-only record of finished cases in ``DIR/journal.jsonl`` (see module docstring);
    ``out = None``: in memory only."""

    def __init__(self, out: str | Path | None, verb: str, params: dict[str, Any]) -> None:
        self.verb = verb
        self.dir = Path(out) if out is not None else None
        self.path = self.dir / JOURNAL if self.dir is not None else None
        self.fingerprint = fingerprint({"verb": verb, "params": params})
        self.records: dict[str, Any] = {}
        self._fd: int | None = None
        header = {"type": "header", "verb": verb, "fingerprint": self.fingerprint,
                  "params": params}
        if self.dir is None:
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        if self.path is not None and self.path.exists():
            self._load(verb)
        else:
            from ..io.outfolder import record

            record(self.dir, [JOURNAL], verb)  # ours from its first byte (outfolder)
            self._fd = self._open()
            self._append(header)

    def _open(self) -> int:
        assert self.path is not None
        return os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def _load(self, verb: str) -> None:
        assert self.path is not None
        raw = self.path.read_bytes()
        cut = raw.rfind(b"\n") + 1
        if cut < len(raw):  # a partial last line from a kill: drop it
            with open(self.path, "r+b") as f:
                f.truncate(cut)
                f.flush()
                os.fsync(f.fileno())
        lines = raw[:cut].decode("utf-8").splitlines()
        try:
            head = json.loads(lines[0]) if lines else {}
        except json.JSONDecodeError:
            head = {}
        if head.get("fingerprint") != self.fingerprint:
            raise InputError(f"{verb}.out", f"{self.dir} holds the journal of a different {verb} "
                             "(scenario hash or parameters differ); refusing to mix results: "
                             "use another output folder or delete " + str(self.path))
        for line in lines[1:]:
            rec = json.loads(line)
            self.records.setdefault(rec["key"], rec["data"])
        self._fd = self._open()

    def _append(self, obj: dict[str, Any]) -> None:
        self._write(_json(obj) + "\n")

    def _write(self, line: str) -> None:
        if self._fd is not None:
            try:
                os.write(self._fd, line.encode("utf-8"))
                os.fsync(self._fd)
            except OSError as e:  # e.g. the disk filled: the records so far stay resumable
                raise OutputError(str(self.path), e.strerror or str(e)) from e

    def __contains__(self, key: str) -> bool:
        return key in self.records

    def add(self, key: str, data: Any) -> None:
        """Record one finished case (durable when this returns, if journaled to a file)."""
        self.add_encoded(key, *encoded(lambda d: d, data))

    def add_encoded(self, key: str, text: str, data: Any) -> None:
        """:meth:`add` of a case already as ``(text, data) = encoded(fn, task)``: the line
        ``{"data":TEXT,"key":KEY,"type":"record"}`` (the bytes of ``_json`` of that record)
        and ``data`` kept, exactly what a reader gets back from the file."""
        if key in self.records:
            return
        self._write('{"data":' + text + ',"key":' + _json(key) + ',"type":"record"}\n')
        self.records[key] = data

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
