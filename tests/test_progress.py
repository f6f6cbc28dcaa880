"""Progress of the long verbs (issue 11 item 7): on only for a terminal, off with --quiet
or --no-progress; the domain reports through callbacks (fractions, (done, total))."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import pytest

import hyforce_mj as hy
from hyforce_mj import figures
from hyforce_mj.cli import build_parser, main
from hyforce_mj.cli.progress import count_bar, enabled, fraction_bar
from hyforce_mj.compare import _scaled


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("flags,tty,on", [((), True, True), ((), False, False),
                                          (("quiet",), True, False),
                                          (("no_progress",), True, False)])
def test_enabled(flags: tuple[str, ...], tty: bool, on: bool) -> None:
    a = argparse.Namespace(quiet="quiet" in flags, no_progress="no_progress" in flags)
    assert enabled(a, _Tty() if tty else io.StringIO()) is on


@pytest.mark.parametrize("verb", ["run", "compare", "sweep", "montecarlo", "video", "figures"])
def test_every_long_verb_takes_quiet(verb: str) -> None:
    need = {"run": ["x.toml"], "compare": ["x.toml"], "sweep": ["x.toml", "--out", "o"],
            "montecarlo": ["x.toml", "--out", "o", "--sigma", "1", "--runs", "1"],
            "video": ["x.toml", "--out", "o.mp4"], "figures": ["--out", "o"]}[verb]
    a = build_parser().parse_args([verb, *need, "--quiet"])
    assert a.quiet and not enabled(a, _Tty())


def test_sampled_run_reports_fractions() -> None:
    """run(progress=) gets increasing fractions in [0, 1] up to the last step."""
    sc = hy.load(figures.NOMINAL).with_values(noise={"sample_time": 1e-3},
                                               run={"duration": 1.0})
    seen: list[float] = []
    hy.run(sc, progress=seen.append)
    assert seen == sorted(seen) and 0 <= seen[0] and seen[-1] <= 1
    assert seen[-1] >= 0.99 and len(seen) >= 99


def test_bars_and_scaling(capsys: pytest.CaptureFixture[str]) -> None:
    frac: list[float] = []
    cb = _scaled(frac.append, 0.8, 0.2)
    assert cb is not None
    cb(0.5)
    assert frac == [pytest.approx(0.9)]
    assert _scaled(None, 0, 1) is None
    with fraction_bar(False, "x") as f, count_bar(False, "y", "z") as g:
        assert f is None and g is None
    with fraction_bar(True, "x") as f, count_bar(True, "y", "z") as g:
        assert f is not None and g is not None
        f(0.5)
        g(1, 4)
    assert "x" in capsys.readouterr().err


@pytest.mark.slow
def test_gallery_reports_each_figure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """gallery(progress=) after every figure, ending at (4, 4); figures stubbed (no runs)."""
    monkeypatch.setattr(figures, "fig7", lambda sc, p: (Path(p), hy.run(
        sc.with_values(run={"duration": 0.1}))))
    for name in ("fig8", "fig9"):
        monkeypatch.setattr(figures, name, lambda sc, p: (Path(p), None))
    calls: list[tuple[int, int]] = []
    figures.gallery(tmp_path, progress=lambda d, t: calls.append((d, t)))
    assert calls == [(0, 4), (1, 4), (2, 4), (3, 4), (4, 4)]
    assert main(["figures", "--out", str(tmp_path / "q"), "--quiet"]) == 0
