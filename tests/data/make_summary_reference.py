"""Record ``hyforce run --json`` summaries (tests/data/summary_reference.json).

Run from the repository root: ``MUJOCO_GL=egl python tests/data/make_summary_reference.py``.
Generated from main at 62061f8 (before the summary became a typed object); regenerated
after the robust-design merge, which added environment, design_ke, design_be (and
design.design_ke, design.design_be), and after the slide merge (scenario_resolved's
environment.mu), and after the compiled closed loop (the arm's closed_loop and
closed_loop_reason); no other value changed. The test
``tests/test_api.py`` holds the typed summary's serialisation to it: the same keys in the same
order, and (reduced runs) the same values. ``versions`` is dropped (it names the machine's
packages). The arm run is recorded for its keys only (its numbers belong to the inner loop).
``modes_never_entered`` and ``guards_never_fired`` (added later, issue 25) are left out too:
the test checks their values apart (``COVERAGE``) and that they follow ``notes``.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).with_name("summary_reference.json")
RUNS = {  # name -> (scenario file, extra CLI arguments)
    "paper_nominal": ("paper_nominal.toml", []),
    "fig9_sigma0p5": ("fig9_sigma0p5.toml", []),
    "discontinuous_bounce": ("discontinuous_bounce.toml", []),
    "arm_nominal": ("arm_nominal.toml", []),
}


def summary(scenario: str, extra: list[str]) -> dict:
    from hyforce_mj.cli import main

    with tempfile.TemporaryDirectory() as d:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = main(["run", str(ROOT / "scenarios" / scenario), "--out", d, "--json", *extra])
        assert rc == 0, rc
    s = json.loads(buf.getvalue())
    s.pop("versions")
    for k in ("modes_never_entered", "guards_never_fired"):
        s.pop(k)
    return s


def main() -> int:
    out = {name: summary(*args) for name, args in RUNS.items()}
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
