"""Installed versions, the lock, and the tested ranges.

* ``hyforce_mj/lock.txt`` is the exact package set behind the README's numbers (a pip
  constraints file); :func:`lock_record` gives its sha256 and whether the installed packages
  match it, for result files (absent optional packages, e.g. without ``[test]``, are no
  mismatch).
* The ranges declared in ``pyproject.toml`` are the ones CI tests (the lock at their lower end,
  the newest releases they allow in .ci/run's compatibility job). :func:`untested` lists the
  installed packages outside them; :func:`warn_untested` says so once per process, in one line
  per package, before anything runs (an upstream release outside the range would otherwise
  surface as an ``AttributeError`` deep in a run).
* Drake (the ``[drake]`` extra, ``[arm] engine = "drake"``) is optional: locked
  (``drake==1.51.1``), recorded (``"absent"`` without it), never required.
"""

from __future__ import annotations

import hashlib
import importlib.metadata as md
import platform
import re
import sys
from functools import cache
from pathlib import Path

from packaging.requirements import InvalidRequirement, Requirement
from packaging.version import InvalidVersion, Version

LOCK = Path(__file__).with_name("lock.txt")
DISTRIBUTION = "hyforce-mj"
#: the packages whose versions a result records
RECORDED = ("numpy", "mujoco", "pin", "scipy", "matplotlib", "example-robot-data", "drake")


def _canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def installed(name: str) -> str | None:
    """The installed version of distribution ``name``, or None."""
    try:
        return md.version(name)
    except md.PackageNotFoundError:
        return None


@cache
def locked() -> dict[str, str]:
    """``{canonical name: version}`` pinned by the lock."""
    out = {}
    for line in LOCK.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, ver = line.split("==", 1)
            out[_canon(name)] = ver.strip()
    return out


def _requirements(name: str, extras: frozenset[str] = frozenset()) -> list[Requirement] | None:
    """Installed distribution ``name``'s requirements that apply here (its markers evaluated
    for this interpreter, with ``extras`` on), or None if ``name`` is not installed."""
    try:
        texts = md.requires(name) or []
    except md.PackageNotFoundError:
        return None
    out = []
    for text in texts:
        try:
            req = Requirement(text)
        except InvalidRequirement:
            continue
        if req.marker is None or any(req.marker.evaluate({"extra": e}) for e in ("", *extras)):
            out.append(req)
    return out


@cache
def required() -> frozenset[str]:
    """Canonical names of what the installed hyforce-mj needs to run: its runtime requirements
    and theirs, followed through the installed metadata (no extras of hyforce-mj's own). Empty
    in a source tree that was not installed."""
    seen: set[tuple[str, frozenset[str]]] = set()
    todo = [(DISTRIBUTION, frozenset[str]())]
    while todo:
        name, extras = todo.pop()
        if (_canon(name), extras) in seen:
            continue
        seen.add((_canon(name), extras))
        for req in _requirements(name, extras) or []:
            todo.append((req.name, frozenset(req.extras)))
    return frozenset(n for n, _ in seen) - {_canon(DISTRIBUTION)}


@cache
def lock_record() -> dict[str, object]:
    """``lock_sha256`` of the lock file and ``lock_match``: True if the installed packages agree
    with the lock where it matters, else the list of ``"name installed (locked X)"``.

    A difference that matters: a package of :func:`required` absent or at another version, or
    any other locked package (the ``test`` and ``dask`` extras' set) installed at another
    version. An absent optional package is not one (``pip install -c lock.txt -e .`` without
    ``[test]`` matches)."""
    text = LOCK.read_bytes()
    needed = required()
    diffs = []
    for name, ver in sorted(locked().items()):
        have = installed(name)
        if have is None and name not in needed:
            continue
        if have != ver:
            diffs.append(f"{name} {have or 'absent'} (locked {ver})")
    return {"lock_sha256": hashlib.sha256(text).hexdigest(),
            "lock_match": True if not diffs else diffs}


def versions() -> dict[str, object]:
    """What makes a result reproducible: the key packages' versions, Python, and the lock."""
    from .version import __version__

    out: dict[str, object] = {"hyforce_mj": __version__, "python": platform.python_version()}
    for name in RECORDED:
        out[name.replace("-", "_")] = installed(name) or "absent"
    out.update(lock_record())
    return out


@cache
def untested() -> tuple[str, ...]:
    """One line per installed runtime dependency outside the declared (tested) range."""
    reqs = _requirements(DISTRIBUTION)  # the runtime ones (no extra)
    if reqs is None:  # a source tree that was not installed
        return ()
    lines = []
    for req in reqs:
        have = installed(req.name)
        if have is None:
            lines.append(f"{req.name} is not installed (required {req.specifier})")
            continue
        try:
            ok = req.specifier.contains(Version(have), prereleases=True)
        except InvalidVersion:
            ok = False
        if not ok:
            lock = locked().get(_canon(req.name))
            lines.append(f"{req.name} {have} is outside the tested range {req.specifier}"
                         + (f" (lock: {lock})" if lock else ""))
    return tuple(lines)


_WARNED = False


def warn_untested() -> None:
    """Print :func:`untested` once per process to stderr (a warning: the run goes on)."""
    global _WARNED
    if _WARNED:
        return
    _WARNED = True
    for line in untested():
        print(f"hyforce-mj: warning: {line}; results may differ from the README's and the arm "
              f"may fail (the tested set: pip install -c {LOCK} ...)", file=sys.stderr)
