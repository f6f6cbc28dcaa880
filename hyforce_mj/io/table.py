"""In-memory tables of the studies (sweep, Monte Carlo): named columns, one row per case.

A cell is a number (int or float), ``None`` where there is none, or a word (a status or a
law name). ``table[name]`` gives a column as a numpy array (float, NaN for None, when the
column holds numbers; object otherwise); ``to_dict()`` feeds ``pandas.DataFrame``;
``to_csv()`` is the CSV file (floats by ``repr``, so they round-trip bit for bit; None as an
empty cell).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

Cell = float | int | str | None


@dataclass(frozen=True)
class Table:
    """Rows of cells under named columns."""

    columns: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]

    def __post_init__(self) -> None:
        bad = [i for i, r in enumerate(self.rows) if len(r) != len(self.columns)]
        if bad:
            raise ValueError(f"rows {bad} do not have {len(self.columns)} cells")

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Cell]]:
        """The rows as dicts (column -> cell)."""
        return (dict(zip(self.columns, r, strict=True)) for r in self.rows)

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name``: float array (NaN where None) if all its cells are numbers or
        None, else an object array."""
        if name not in self.columns:
            raise KeyError(f"{name!r}; columns: {', '.join(self.columns)}")
        k = self.columns.index(name)
        cells = [r[k] for r in self.rows]
        if all(c is None or isinstance(c, int | float) and not isinstance(c, bool)
               for c in cells):
            return np.array([np.nan if c is None else float(c) for c in cells])
        return np.array(cells, dtype=object)

    def to_dict(self) -> dict[str, list[Cell]]:
        """Column -> list of cells (``pandas.DataFrame(table.to_dict())``)."""
        return {c: [r[k] for r in self.rows] for k, c in enumerate(self.columns)}

    def to_csv(self) -> str:
        """CSV text: a header line, then one line per row."""
        return "\n".join([",".join(self.columns)] + [",".join(map(_text, r)) for r in self.rows]) + "\n"

    @classmethod
    def from_records(cls, columns: Sequence[str], records: Sequence[dict[str, Any]]) -> Table:
        """A table of ``columns`` taken from each record (a dict) in order."""
        return cls(tuple(columns), tuple(tuple(r[c] for c in columns) for r in records))


def _text(c: Cell) -> str:
    if c is None:
        return ""
    return c if isinstance(c, str) else repr(c)
