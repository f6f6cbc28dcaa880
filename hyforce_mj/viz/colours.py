"""Mode colours (matplotlib names), shared by the figures and the film: the built-in laws'
position (q=0) blue and force (q=1) red, an affine law's modes by name (:func:`mode_colours`),
and a trajectory drawn in pieces of constant mode q in its modes' colours."""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np

MODE_COLOURS = {0: "tab:blue", 1: "tab:red"}
MODE_NAMES = {0: "position (q=0)", 1: "force (q=1)"}
_MORE_COLOURS = ("tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
                 "tab:cyan", "tab:gray")  # modes q >= 2 of an affine law
#: fixed colours of the common mode names (case ignored); any other name gets a palette colour
#: from a hash of the name: the same name has the same colour in every law, figure and film
NAMED_MODE_COLOURS = {"position": "tab:blue", "approach": "tab:blue", "force": "tab:red"}
_NAME_PALETTE = tuple(c for c in _MORE_COLOURS if c != "tab:gray")  # grey reads as "no mode"


def _mode_colour(q: int) -> str:
    return MODE_COLOURS.get(q) or _MORE_COLOURS[(q - 2) % len(_MORE_COLOURS)]


def _mode_name(q: int) -> str:
    return MODE_NAMES.get(q) or f"mode q={q}"


def mode_colours(names: Sequence[str]) -> list[str]:
    """A matplotlib colour per mode, keyed by its name: ``NAMED_MODE_COLOURS`` (position and
    approach blue, force red: the built-in laws' colours), any other name the palette entry
    its CRC-32 picks. Within one law a colour already taken moves on to the next free palette
    entry (two modes never share a colour while the palette lasts)."""
    out: list[str] = []
    for n in names:
        c = NAMED_MODE_COLOURS.get(n.lower())
        if c is None or c in out:
            k = zlib.crc32(n.encode("utf-8"))
            ring = [_NAME_PALETTE[(k + i) % len(_NAME_PALETTE)] for i in range(len(_NAME_PALETTE))]
            c = next((r for r in ring if r not in out), ring[0])
        out.append(c)
    return out


def _mode_arcs(ax: Any, x: np.ndarray, y: np.ndarray, q: np.ndarray,
               names: Sequence[str] | None = None, **kw: Any) -> None:
    """Plot (x, y) in pieces of constant q, each in its mode's colour; ``names``: the law's
    mode names (legend "name (q=i)", colours by name: :func:`mode_colours`), else the
    built-in laws' "position (q=0)", "force (q=1)" and colours by index."""
    if len(x) == 0:
        return
    cols = mode_colours(names) if names else []
    cuts = np.flatnonzero(np.diff(q) != 0) + 1
    starts = np.r_[0, cuts]
    ends = np.r_[cuts, len(x)]
    seen: set[int] = set()
    for a, b in zip(starts, ends, strict=True):
        m = int(q[a])
        named = names is not None and 0 <= m < len(names)
        name = f"{names[m]} (q={m})" if named else _mode_name(m)  # type: ignore[index]
        lab = name if m not in seen and kw.get("label", True) else None
        seen.add(m)
        ax.plot(x[a:b], y[a:b], color=cols[m] if named else _mode_colour(m),
                lw=kw.get("lw", 1.6), label=lab, alpha=kw.get("alpha", 1.0))
