"""Paper figures: PNGs of the expected size; Fig. 8 draws one trajectory per stiffness."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy
from hyforce_mj import figures
from hyforce_mj.cli import main
from hyforce_mj.errors import InputError

PNG = b"\x89PNG\r\n\x1a\n"


def _png_size(p: Path) -> tuple[int, int]:
    b = p.read_bytes()
    assert b[:8] == PNG
    return int.from_bytes(b[16:20], "big"), int.from_bytes(b[20:24], "big")


@pytest.fixture(scope="module")
def sc():
    return hy.load(figures.NOMINAL)


def test_fig8_one_line_per_stiffness(sc, tmp_path: Path) -> None:
    kes = (5.0, 50.0)
    p, lines = figures.fig8(sc, tmp_path / "f8.png", kes)
    assert _png_size(p) == (975, 715)  # 7.5 x 5.5 in at 130 dpi
    assert sorted(lines) == list(kes)
    for ke in kes:
        d = hy.run(figures.redesign(sc, ke)).data
        x, y = lines[ke].get_data()
        np.testing.assert_allclose(x, d[:, 2])
        np.testing.assert_allclose(y, d[:, 3])
        assert abs(d[-1, 2] - 5.0 / ke) < 1e-3  # settles at fd/ke
        assert hy.run(figures.redesign(sc, ke)).summary.bounces == 0


@pytest.mark.slow
def test_fig7_fig9(sc, tmp_path: Path) -> None:
    p, res = figures.fig7(sc, tmp_path / "f7.png")
    assert _png_size(p) == (975, 715)
    assert res.summary.switches == 1
    short = sc.with_values(run={"duration": 3.0})
    p, runs = figures.fig9(short, tmp_path / "f9.png", sigmas=(0.5, 2.0))
    assert _png_size(p) == (975, 715)
    assert len(runs) == 3 and runs[0].sample_time == 0.0
    sw = [r.summary.switches for r in runs]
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
    assert e.value.field == "figures.sweep" and "x0_hybrid" in e.value.message


@pytest.mark.slow
def test_from_runs_and_cli(sc, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    hy.write_run(hy.run(sc.with_values(run={"duration": 3.0})), a)
    hy.write_run(hy.run(sc.with_values(initial={"x1": -0.5}, run={"duration": 3.0})), b)
    assert main(["figures", "--out", str(tmp_path / "g"), "--runs", str(a), str(b)]) == 0
    assert _png_size(tmp_path / "g" / "runs.png") == (975, 715)
    with pytest.raises(InputError) as e:
        figures.from_runs([tmp_path], tmp_path / "x.png")
    assert e.value.field == "figures.runs"
    with pytest.raises(InputError) as e:
        figures.gallery(tmp_path / "h", scenario=tmp_path / "nope.toml")
    assert e.value.field == "figures.scenario"


def test_cli_reports_the_flag(tmp_path: Path, capsys) -> None:
    """The domain names its field (figures.scenario); the CLI reports the flag typed."""
    assert main(["figures", "--out", str(tmp_path / "h"), "--scenario", str(tmp_path / "no.toml")]) == 2
    assert capsys.readouterr().err == f"hyforce: error: --scenario: no such file: {tmp_path / 'no.toml'}\n"


def test_boundaries_read_both_table_formats(tmp_path: Path) -> None:
    """table.csv with status columns (numbers only in x0_*) and an older one with '<-1000.0'
    and 'none:zeno' in the x0 cells give the same boundaries."""
    new = tmp_path / "new.csv"
    new.write_text("ke,x0_hybrid,x0_discontinuous,x0_threshold,x0_hybrid_status,"
                   "x0_discontinuous_status,x0_threshold_status\n"
                   "1.0,-1000.0,-1000.0,,beyond_cap,beyond_cap,zeno\n"
                   "10.0,-31.8,-41.2,-20.8,ok,ok,ok\n")
    old = tmp_path / "old.csv"
    old.write_text("ke,x0_hybrid,x0_discontinuous,x0_threshold\n"
                   "1.0,<-1000.0,<-1000.0,none:zeno\n10.0,-31.8,-41.2,-20.8\n")
    for t in (new, old):
        ke, cols = figures.boundaries(t)
        assert ke.tolist() == [1.0, 10.0]
        x0, bound = cols["hybrid"]
        assert x0.tolist() == [-1000.0, -31.8] and bound.tolist() == [True, False]
        x0, bound = cols["threshold"]
        assert np.isnan(x0[0]) and x0[1] == -20.8 and not bound.any()
    assert figures._reasons(t) == {("threshold", 1.0): "zeno"}  # marked on the plot, not dropped


@pytest.mark.slow
def test_fig9_noise_is_the_shipped_noise_set(sc, tmp_path: Path) -> None:
    """One source of truth: Fig. 9's noisy runs are the shipped fig9_sigma*.toml runs (same
    sigma, sample time, seed, hence the same switch counts the README quotes)."""
    shipped = {s: hy.load(f) for s, f in zip((0.01, 0.5, 1.0, 2.0), figures.NOISE_SET, strict=True)}
    assert sorted(figures.noise_set()) == sorted(shipped)
    _, runs = figures.fig9(sc, tmp_path / "f9.png", sigmas=(1.0, 2.0))
    for sigma, r in zip((1.0, 2.0), runs[1:], strict=True):
        ref = shipped[sigma]
        assert r.scenario.noise == ref.noise
        assert r.metrics.switches == hy.run(ref).metrics.switches
    assert figures.noisy(sc, 2.0).noise == shipped[2.0].noise


def test_position_lyapunov_decreases_along_the_position_loop() -> None:
    """V_P is the position loop's energy: non-increasing along its flow (scipy reference,
    free flight and contact), zero at the in-contact equilibrium (xP, 0)."""
    from scipy.integrate import solve_ivp

    from hyforce_mj.plots import position_lyapunov

    des = hy.design(ke=10.0, be=0.3, fd=5.0)
    view = {"kp": 2.0, "x1d": des.x1d, "xP": des.xP}
    ke, be, kp, kd = 10.0, 0.3, 2.0, 0.5

    def f(_t: float, y: np.ndarray) -> list[float]:
        c = y[0] >= 0
        return [y[1], -kp * (y[0] - des.x1d) - kd * y[1] - c * (ke * y[0] + be * y[1])]

    sol = solve_ivp(f, (0, 15), [-1.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-12,
                    max_step=5e-3)
    v = position_lyapunov(view, sol.y[0], sol.y[1])
    assert np.all(np.diff(v) <= 1e-9 * v[0])
    assert abs(float(position_lyapunov(view, np.array(des.xP), np.array(0.0)))) < 1e-12
    assert v[-1] < 1e-4 * v[0]  # converges to (xP, 0)


def test_design_drawing_closed_ellipse_and_legend(sc) -> None:
    """V_F = r_max touches x1 = 0 and spans [0, 2 fd/ke] (closed form), the axes hold it,
    v* is its tangent point; the legend names every drawn set; the discontinuous law draws
    neither gamma lines nor V_F."""
    from matplotlib.figure import Figure

    from hyforce_mj.plots import design_limits, draw_design, ellipse_box, tangent_velocity
    from hyforce_mj.summary import design_view

    des = design_view(sc)
    x0, x1, y0, y1 = ellipse_box(des)
    assert abs(x0) < 1e-12 and abs(x1 - 2 * 5.0 / 10.0) < 1e-12
    assert abs(tangent_velocity(des) - 4.4007) < 1e-4
    (a, b), (c, d) = design_limits(des, (-1.1, 0.6), (-0.5, 2.8))
    assert a <= -1.1 and b > x1 and c < y0 and d > y1
    ax = Figure().subplots()
    draw_design(ax, des, (a, b), (c, d), start=(-1.0, 0.0))
    labels = " ".join(ax.get_legend_handles_labels()[1])
    for word in ("V_P", r"$V_F$ level sets", r"r_{max}", "v^*", r"\gamma_1", r"\gamma_2"):
        assert word in labels
    ax = Figure().subplots()
    draw_design(ax, design_view(hy.load(figures.SHIPPED / "discontinuous_bounce.toml")),
                (-5.0, 1.0), (-5.0, 6.0))
    labels = " ".join(ax.get_legend_handles_labels()[1])
    assert "gamma" not in labels and "V_F" not in labels and "V_P" in labels


def test_runs_of_other_designs_draw_no_design(sc, tmp_path: Path) -> None:
    from hyforce_mj.summary import design_view

    a = design_view(sc)
    assert figures.same_design(a, dict(a))
    assert not figures.same_design(a, design_view(figures.redesign(sc, 25.0)))
    assert figures._plural(1, "switch") == "1 switch" and figures._plural(3, "switch") == "3 switches"
