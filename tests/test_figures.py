"""Paper figures: PNGs of the expected size; Fig. 8 draws one trajectory per stiffness."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import pytest

from hyforce_mj import figures
from hyforce_mj.errors import InputError
from hyforce_mj.output import write_run
from hyforce_mj.run import run
from hyforce_mj.scenario import load

PNG = b"\x89PNG\r\n\x1a\n"


def _png_size(p: Path) -> tuple[int, int]:
    b = p.read_bytes()
    assert b[:8] == PNG
    return int.from_bytes(b[16:20], "big"), int.from_bytes(b[20:24], "big")


@pytest.fixture(scope="module")
def sc():
    return load(figures.NOMINAL)


def test_fig8_one_line_per_stiffness(sc, tmp_path: Path) -> None:
    kes = (5.0, 50.0)
    p, lines = figures.fig8(sc, tmp_path / "f8.png", kes)
    assert _png_size(p) == (975, 715)  # 7.5 x 5.5 in at 130 dpi
    assert sorted(lines) == list(kes)
    for ke in kes:
        d = run(figures.redesign(sc, ke)).solution.data
        x, y = lines[ke].get_data()
        np.testing.assert_allclose(x, d[:, 2])
        np.testing.assert_allclose(y, d[:, 3])
        assert abs(d[-1, 2] - 5.0 / ke) < 1e-3  # settles at fd/ke
        assert run(figures.redesign(sc, ke)).summary()["bounces"] == 0


def test_fig7_fig9(sc, tmp_path: Path) -> None:
    p, res = figures.fig7(sc, tmp_path / "f7.png")
    assert _png_size(p) == (975, 715)
    assert res.summary()["switches"] == 1
    short = sc.with_values(run={"duration": 3.0})
    p, runs = figures.fig9(short, tmp_path / "f9.png", sigmas=(0.5, 2.0))
    assert _png_size(p) == (975, 715)
    assert len(runs) == 3 and runs[0].sample_time == 0.0
    sw = [r.summary()["switches"] for r in runs]
    assert sw[0] == 1 and sw[2] > sw[0]  # large noise chatters even with hysteresis


def test_sweep_plot(tmp_path: Path) -> None:
    t = tmp_path / "table.csv"
    with open(t, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["ke", "x1d", "v_max", "kf", "x0_hybrid", "x0_discontinuous", "x0_threshold"])
        for ke, a, b, c in ((1, -20, -3, -10), (10, -5, -0.5, -2), (100, -0.5, -0.1, -0.3)):
            w.writerow([ke, 1, 1, 1, a, b, c])
    assert _png_size(figures.sweep_plot(t, tmp_path / "s.png")) == (910, 624)
    bad = tmp_path / "bad.csv"
    bad.write_text("ke,x1d\n1,2\n")
    with pytest.raises(InputError) as e:
        figures.sweep_plot(bad, tmp_path / "b.png")
    assert e.value.field == "--sweep" and "x0_hybrid" in e.value.message


def test_from_runs_and_cli(sc, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    write_run(run(sc.with_values(run={"duration": 3.0})), a)
    write_run(run(sc.with_values(initial={"x1": -0.5}, run={"duration": 3.0})), b)
    p = argparse.ArgumentParser()
    figures.add_parser(p.add_subparsers())
    args = p.parse_args(["figures", "--out", str(tmp_path / "g"), "--runs", str(a), str(b)])
    assert args.func(args) == 0
    assert _png_size(tmp_path / "g" / "runs.png") == (975, 715)
    with pytest.raises(InputError) as e:
        figures.from_runs([tmp_path], tmp_path / "x.png")
    assert e.value.field == "--runs"
    with pytest.raises(InputError) as e:
        figures.gallery(tmp_path / "h", scenario=tmp_path / "nope.toml")
    assert e.value.field == "--scenario"
