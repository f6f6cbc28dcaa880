"""The run folder's figures (``phase.png``, ``timeseries.png``), drawn from the decimated rows
and summary.json; ``write_run`` writes the whole folder (the data: :mod:`hyforce_mj.io.output`)
and ``plot_run`` redraws a saved folder's figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..io import output
from ..io.results import read_trajectory
from ..loop.run import RunResult
from ..sim.trajectory import COLUMNS


def write_run(res: RunResult, out: str | Path, *, force: bool = False) -> dict[str, Any]:
    """The run folder whole: ``summary.json``, ``trajectory.csv``, ``jumps.csv`` and the
    figures, beside any files of yours in ``out`` (see :func:`hyforce_mj.io.output.write_run`:
    a folder holding others' files is refused unless ``force``); returns summary.json's
    object."""
    return output.write_run(res, out, force=force, draw=draw)


def draw(folder: Path, data: np.ndarray, summary: dict[str, Any]) -> list[Path]:
    """``phase.png`` and ``timeseries.png`` of a run in ``folder``: its rows (columns
    ``trajectory.COLUMNS``) and its summary.json object (the design, an affine law's modes)."""
    from .plots import phase_portrait, time_series

    des = summary.get("design")
    title = f"{summary['scenario']} ({summary['plant']}, {summary['law']})"
    iv, it = summary.get("impact_velocity"), summary.get("impact_time")
    impact = (0.0, float(iv)) if iv is not None and it is not None else None
    modes, law = _mode_names(summary), _affine_law(summary)
    contact = _contact(summary)
    return [
        phase_portrait([(data, summary["scenario"])], des, folder / "phase.png", title, impact,
                       modes=modes, law=law, contact=contact),
        time_series(data, des, folder / "timeseries.png", title, modes, law),
    ]


def _mode_names(summary: dict[str, Any]) -> list[str] | None:
    """An affine law's mode names, from the summary's resolved scenario (else None)."""
    modes = summary.get("scenario_resolved", {}).get("controller", {}).get("mode")
    return [str(m["name"]) for m in modes] if isinstance(modes, list) else None


def _affine_law(summary: dict[str, Any]) -> Any:
    """An affine law's controller, rebuilt from the summary's resolved scenario (its
    ``mode`` and ``guard`` tables), else None (a built-in law: drawn as before)."""
    from ..core.affine import parse

    c = summary.get("scenario_resolved", {}).get("controller", {})
    if c.get("law") != "affine" or not isinstance(c.get("mode"), list):
        return None
    return parse(c["mode"], c.get("guard"))


def _contact(summary: dict[str, Any]) -> str:
    """The contact law the run met: the resolved scenario's, "unilateral" on the arm
    (MuJoCo's contact cannot pull)."""
    if summary.get("plant") == "arm":
        return "unilateral"
    return str(summary.get("scenario_resolved", {}).get("plant", {}).get("contact", "bilateral"))


def plot_run(folder: str | Path) -> list[Path]:
    """Redraw a saved run's figures from summary.json and trajectory.csv."""
    from ..errors import InputError

    folder = Path(folder)
    sj, tc = folder / "summary.json", folder / "trajectory.csv"
    if not sj.is_file() or not tc.is_file():
        raise InputError(str(folder), "not a result folder (needs summary.json and "
                                      "trajectory.csv)")
    summary = json.loads(sj.read_text())
    data = read_trajectory(tc)
    if data.shape[1] != len(COLUMNS):
        raise InputError(str(tc), f"expected {len(COLUMNS)} columns {COLUMNS}")
    return draw(folder, data, summary)
