"""Printing and writing what a verb reports (JSON on stdout, an optional JSON file)."""

from __future__ import annotations

from typing import Any

from ..io.outfolder import claim, claim_file, write_file_text
from ..io.results import dumps


def print_json(obj: Any) -> None:
    print(dumps(obj))


def emit(obj: dict[str, Any], out: str | None, as_json: bool, verb: str = "",
         force: bool = False) -> bool:
    """Write ``obj`` whole to ``out`` (if given: ``outfolder.write_file_text``, a file not
    written by hyforce replaced only with ``force``); print it if ``as_json``. Returns
    as_json."""
    if out:
        write_file_text(out, dumps(obj) + "\n", "--out", verb, force=force)
    if as_json:
        print_json(obj)
    return as_json


def check_out(out: str | None, *, folder: bool = False, force: bool = False,
              names: tuple[str, ...] = ()) -> None:
    """Refuse a ``--out`` that cannot be written before the verb works (one line naming the
    path and the reason, exit 2): a FILE (``emit``; ``outfolder.claim_file``) or, with
    ``folder``, a folder the verb writes into (``outfolder.claim``: others' files there
    need ``force``; ``names``: the files it writes there, never another's)."""
    if out:
        if folder:
            claim(out, "--out", force=force, names=names)
        else:
            claim_file(out, "--out", force=force)
