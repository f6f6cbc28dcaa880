"""The scope in which a plant may reuse the models it built (a study's tasks): a light module
(no engine imported), so that the study executor can open it for any study. The arm's cache
of built worlds (:mod:`hyforce_mj.arm.worlds`) reads it."""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_LOCAL = threading.local()


def enabled() -> bool:
    """Whether this thread is inside :func:`shared_worlds` and ``HYFORCE_REUSE_WORLDS`` is not
    0."""
    return getattr(_LOCAL, "depth", 0) > 0 \
        and os.environ.get("HYFORCE_REUSE_WORLDS", "1").strip() != "0"


@contextmanager
def shared_worlds() -> Iterator[None]:
    """Within the block, on this thread, plants reuse the models they built before (see
    :mod:`hyforce_mj.arm.worlds` for what is reused and what forces a rebuild)."""
    _LOCAL.depth = getattr(_LOCAL, "depth", 0) + 1
    try:
        yield
    finally:
        _LOCAL.depth -= 1
