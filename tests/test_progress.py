"""Progress of the long verbs (issue 11 item 7): on only for a terminal, off with --quiet
or --no-progress; the domain reports through callbacks (fractions, (done, total))."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import pytest

import hyforce_mj as hy
from hyforce_mj.cli import build_parser, main
from hyforce_mj.cli.progress import count_bar, enabled, fraction_bar
from hyforce_mj.studies.compare import _scaled
from hyforce_mj.viz import figures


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


def _tick_then_wait(x: float) -> float:
    """A case that reports 0.3 of itself done, then runs on for 1.5 s (3 redraw periods)."""
    import time

    from hyforce_mj.studies import executor

    executor.tick(0.3)
    time.sleep(1.5)
    return x


class _Bar:
    """tqdm's place in run_journaled: records every position it is drawn at."""

    seen: list[float] = []

    def __init__(self, total: int, initial: int = 0, **_: object) -> None:
        self.total, self.n = total, initial

    def refresh(self) -> None:
        _Bar.seen.append(self.n)

    def close(self) -> None:
        pass


@pytest.mark.slow
def test_study_bar_advances_while_its_first_cases_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two cases at once (one in a forked pool worker, one in this process), each ticking
    0.3 and then running 1.5 s: the bar shows 0.6 before either ends (a finished case
    counts 1 in all, so any end puts it >= 1.3), then exactly 2, never going back."""
    import tqdm

    from hyforce_mj.studies import executor
    from hyforce_mj.studies.executor import run_journaled
    from hyforce_mj.studies.journal import Journal

    monkeypatch.setattr(tqdm, "tqdm", _Bar)
    _Bar.seen = []
    with Journal(None, "t", {}) as jr:
        run_journaled(_tick_then_wait, [1.0, 2.0], ["a", "b"], jr, 2, None, "t", "case", 2,
                      True)
    assert 0.6 in _Bar.seen and _Bar.seen.index(0.6) < _Bar.seen.index(1.3)
    assert _Bar.seen[-1] == 2 and _Bar.seen == sorted(_Bar.seen)
    assert executor._TICKS is None  # no bar: tick is a no-op again
    executor.tick(1.0)


def test_sweep_ticks_its_simulated_time(monkeypatch: pytest.MonkeyPatch) -> None:
    """A sweep case reports each run's simulated time D over (its bound of runs * D): every
    run of paper_nominal at ke = 10 is certified at D, so the ticks sum to runs / 46."""
    import importlib

    from hyforce_mj.studies.sweep_case import Case, boundary

    sweep_mod = importlib.import_module("hyforce_mj.studies.sweep_case")  # hy.sweep is the function

    got: list[float] = []
    monkeypatch.setattr(sweep_mod, "tick", got.append)
    sc = hy.load(Path(__file__).resolve().parents[1] / "scenarios" / "paper_nominal.toml")
    rec = boundary(Case(sc.raw, 10.0, "hybrid", hy.SweepParams(ke=(10.0,))))
    assert rec["max_duration"] == sc.run.duration  # no reruns
    assert len(got) == rec["runs"] and got == [pytest.approx(1 / 46, rel=1e-15)] * rec["runs"]
