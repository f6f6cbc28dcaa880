"""Paper figures: PNGs of the expected size; Fig. 8 draws one trajectory per stiffness."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

import hyforce_mj as hy
from hyforce_mj.cli import main
from hyforce_mj.errors import InputError
from hyforce_mj.viz import figures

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

    from hyforce_mj.viz.design_drawing import position_lyapunov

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

    from hyforce_mj.loop.summary import design_view
    from hyforce_mj.viz.design_drawing import design_limits, draw_design, ellipse_box, tangent_velocity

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
    from hyforce_mj.loop.summary import design_view

    a = design_view(sc)
    assert figures.same_design(a, dict(a))
    assert not figures.same_design(a, design_view(figures.redesign(sc, 25.0)))
    assert figures._plural(1, "switch") == "1 switch" and figures._plural(3, "switch") == "3 switches"


def test_fig9_says_the_scenarios_own_noise_and_stages(sc, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Fig. 9 of a scenario with its own noise and [sensor]: the reference curve is labelled
    with what acted (not "no noise") and the title names the stages every run has; the
    paper's nominal case keeps "no noise" and its title."""
    seen: list[tuple[list[str], str]] = []

    def record(curves, des, path, title, **kw):  # noqa: ANN001, ANN003, ANN202
        seen.append(([lab for _, lab in curves], title))
        return Path(path)

    monkeypatch.setattr(figures, "phase_portrait", record)
    short = sc.with_values(run={"duration": 1.0})
    noisy = short.with_values(noise={"force_std": 0.5, "sample_time": 1e-3, "seed": 1},
                              sensor={"lowpass_hz": 50.0, "delay": 2})
    figures.fig9(noisy, tmp_path / "a.png", sigmas=(1.0,))
    figures.fig9(short, tmp_path / "b.png", sigmas=(1.0,))
    (lab_noisy, title_noisy), (lab_clean, title_clean) = seen
    assert lab_noisy[0] == "sigma 0.5 N, low-pass 50 Hz, delay 2 samples (2 ms), every 1 ms"
    assert title_noisy.endswith("\nin every run: low-pass 50 Hz, delay 2 samples (2 ms), "
                                "every 1 ms")
    assert lab_clean[0] == "no noise" and "\n" not in title_clean


# --- affine laws (issue 25 item 7): their own mode names, colours, guards and equilibria ----

SOFTLAND = {  # approach (a velocity loop with a weak spring), land (press at 0.2 mm/s), force
    "plant": {"kind": "reduced", "mass": 1.0, "contact": "bilateral"},
    "environment": {"ke": 10.0, "be": 0.3},
    "controller": {"law": "affine", "fd": 5.0, "mode": [
        {"name": "approach", "u": {"x1": -2.0, "x2": -20.0, "const": 2.0}},
        {"name": "land", "u": {"x2": -10.0, "fc": 1.0, "const": 2.0}},
        {"name": "force", "u": {"x2": -5.0, "fc": -1.0, "const": 10.0}},
        {"name": "retract", "u": {"x1": -4.0, "x2": -4.0, "const": -8.0}}],
        "guard": [
        {"from": "approach", "to": "land", "when": {"fc": 1.0, "const": -0.5}},
        {"from": "land", "to": "force", "when": {"fc": 1.0, "const": -4.0}},
        {"from": "force", "to": "retract", "when": {"fc": -1.0, "const": 0.1}}]},
    "initial": {"x1": -1.0, "x2": 0.0, "q": "approach"},
    "run": {"duration": 30.0},
}


def _softland(**initial: object) -> hy.Scenario:
    from hyforce_mj.scenario import from_dict

    doc = {**SOFTLAND, "initial": {**SOFTLAND["initial"], **initial}}
    return from_dict(doc, name="softland")


def test_affine_equilibria_closed_form() -> None:
    """Each mode's rest points by hand (u = a x1 + b x2 + c fc + d at x2 = 0; free flight
    fc = 0, contact fc = ke x1): approach's contact point 2/12 mm is in its jump set
    (fc = 1.67 N >= 0.5 N), land has none (no restoring term, d = 2 N), force rests at
    10/20 = 0.5 mm (fc = 5 N), retract at -8/4 = -2 mm in free flight; a push mode
    u = 20 x1 + 1 at -1/20 mm, unstable; u = fc - 20 x2 rests anywhere. Each point is a zero
    of the closed loop's u - fc, and the unilateral contact gives the same list."""
    from hyforce_mj.core.affine import Affine, AffineController, Measurement
    from hyforce_mj.viz.affine_drawing import affine_equilibria

    sc = _softland()
    law = sc.affine
    assert law is not None
    eq = affine_equilibria(law, 10.0, 0.3)
    got = [(e.name, e.x1, e.contact, e.stable) for e in eq]
    assert got == [("force", pytest.approx(0.5, abs=1e-15), True, True),
                   ("retract", pytest.approx(-2.0, abs=1e-15), False, True)]
    assert eq[0].fc == pytest.approx(5.0, abs=1e-14) and eq[1].fc == 0.0
    for e in eq:  # the closed loop is at rest there: u(x1, 0, fc) - fc = 0
        fc = 10.0 * e.x1 if e.contact else 0.0
        assert abs(law.output(e.mode, Measurement(e.x1, 0.0, fc)) - fc) < 1e-12
    assert affine_equilibria(law, 10.0, 0.3, "unilateral") == eq
    more = AffineController(("push", "hold"), (Affine(20.0, 0.0, 0.0, 1.0), Affine(0.0, -20.0, 1.0, 0.0)),
                            ((), ()))
    got = [(e.name, e.x1, e.contact, e.stable) for e in affine_equilibria(more, 10.0, 0.3)]
    assert got == [("push", pytest.approx(-0.05, abs=1e-15), False, False),
                   ("hold", None, False, None), ("hold", None, True, None)]


def test_affine_runs_settle_at_the_drawn_equilibria() -> None:
    """A long exact run settles at the equilibrium of the mode it ends in: approach -> land ->
    force from x1 = -1 mm ends at rest at 0.5 mm (5 N); started in retract at -1 mm it ends at
    -2 mm in free flight."""
    from hyforce_mj.viz.affine_drawing import affine_equilibria

    sc = _softland()
    law = sc.affine
    assert law is not None
    eq = {e.name: e for e in affine_equilibria(law, 10.0, 0.3)}
    for start, mode in (("approach", "force"), ("retract", "retract")):
        res = hy.run(_softland(q=start))
        assert res.modes[int(res.data[-1, 6])] == mode
        assert abs(res.data[-1, 2] - eq[mode].x1) < 1e-6 and abs(res.data[-1, 3]) < 1e-6
    assert res.summary.switches == 0


def test_affine_phase_portrait_draws_its_own_modes_and_equilibria() -> None:
    """The legend names the law's modes (not "position (q=0)", "force (q=1)"), its guards, and
    only the equilibria it has (force at (0.5, 0), retract off the canvas but within one span:
    on it), not the built-in laws' (fd/ke, 0) and (xP, 0); arcs coloured by mode name."""
    from matplotlib.colors import to_rgba

    from hyforce_mj.loop.summary import design_view
    from hyforce_mj.viz.plots import phase_figure

    sc = _softland().with_values(run={"duration": 12.0})
    res = hy.run(sc)
    fig = phase_figure([(res.data, "softland")], design_view(sc), modes=list(res.modes),
                       law=sc.affine)
    ax = fig.axes[0]
    handles, labels = ax.get_legend_handles_labels()
    assert "approach (q=0)" in labels and "land (q=1)" in labels and "force (q=2)" in labels
    assert "approach→land: fc ≥ 0.5 N" in labels and "force→retract: fc ≤ 0.1 N" in labels
    eq = [lab for lab in labels if "equilibrium" in lab]
    assert eq == ["force equilibrium in contact: x1 = 0.5 mm, fc = 5 N",
                  "retract equilibrium in free flight: x1 = -2 mm"]
    marker = handles[labels.index(eq[0])]
    assert marker.get_xdata()[0] == pytest.approx(0.5) and marker.get_ydata()[0] == 0.0
    assert not any("position" in lab or "f_d/k_e" in lab for lab in labels)
    assert ax.get_xlim()[0] < -2.0  # the free-flight equilibrium is on the canvas
    arcs = {lab: h for h, lab in zip(handles, labels, strict=True) if "(q=" in lab}
    assert to_rgba(arcs["approach (q=0)"].get_color()) == to_rgba("tab:blue")
    assert to_rgba(arcs["force (q=2)"].get_color()) == to_rgba("tab:red")


def test_built_in_portrait_keeps_its_drawing(sc) -> None:
    """The built-in laws keep their drawing: modes by index, (xP, 0) and (fd/ke, 0)."""
    from hyforce_mj.loop.summary import design_view
    from hyforce_mj.viz.plots import phase_figure

    res = hy.run(sc.with_values(run={"duration": 3.0}))
    ax = phase_figure([(res.data, "n")], design_view(sc)).axes[0]
    labels = ax.get_legend_handles_labels()[1]
    for lab in ("position (q=0)", "force (q=1)", "position equilibrium in contact",
                r"force equilibrium $(f_d/k_e, 0)$"):
        assert lab in labels


def test_mode_colours_by_name() -> None:
    """The same name has the same colour in every law; approach and position blue, force red
    (the built-in laws' colours by index); two modes of one law never share one."""
    from hyforce_mj.viz.colours import MODE_COLOURS, mode_colours

    assert mode_colours(["position", "force"]) == [MODE_COLOURS[0], MODE_COLOURS[1]]
    a = mode_colours(["approach", "land", "force"])
    b = mode_colours(["land", "position", "press", "force", "Force2"])
    assert a[0] == b[1] == "tab:blue" and a[2] == b[3] == "tab:red" and a[1] == b[0]
    many = mode_colours(["position", "approach", "force", "a", "b", "c", "d", "e"])
    assert len(set(many)) == len(many)


@pytest.mark.slow
def test_run_stopped_before_the_surface_no_layout_warning_one_line(tmp_path: Path, capsys) -> None:
    """Issue 25 item 8: a chatter_dwell stop in free flight (sigma = 2 N fires the affine
    law's 0.5 N guard at once) drew the surface label far off the axes ("Tight layout not
    applied") and printed "run failed: run failed (zeno)"."""
    import warnings

    import tomli_w

    doc = {**SOFTLAND, "noise": {"force_std": 2.0, "sample_time": 1e-3, "seed": 1},
           "run": {"duration": 10.0, "chatter_dwell": 5e-3}}
    p = tmp_path / "softchat.toml"
    p.write_text(tomli_w.dumps(doc))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rc = main(["run", str(p), "--out", str(tmp_path / "o")])
    assert rc == 3
    assert not [w for w in caught if "Tight layout" in str(w.message)]
    assert capsys.readouterr().err == (
        "hyforce: run failed (zeno): mode chatters: jumps 0.001 s apart (< chatter_dwell = "
        "0.005 s) at t = 0.15 s (step 150)\n")


@pytest.mark.slow
def test_runs_figure_of_affine_folders(tmp_path: Path, monkeypatch) -> None:
    """runs.png (figures.from_runs) draws an affine law as itself when every folder ran it,
    nothing of a design when the folders ran different affine laws."""
    from hyforce_mj.viz import plots

    calls: list[dict] = []
    real = plots.phase_portrait
    monkeypatch.setattr(figures, "phase_portrait", lambda *a, **kw: calls.append(kw) or real(*a, **kw))
    short = {"run": {"duration": 3.0}}
    hy.write_run(hy.run(_softland().with_values(**short)), tmp_path / "a")
    hy.write_run(hy.run(_softland(x1=-0.5).with_values(**short)), tmp_path / "b")
    modes = [dict(m) for m in SOFTLAND["controller"]["mode"]]
    modes[1] = {"name": "land", "u": {"x2": -10.0, "fc": 1.0, "const": 3.0}}  # same design view
    other = _softland().with_values(controller={"mode": modes}, **short)
    hy.write_run(hy.run(other), tmp_path / "c")
    figures.from_runs([tmp_path / "a", tmp_path / "b"], tmp_path / "ab.png")
    assert calls[-1]["law"].modes == ("approach", "land", "force", "retract")
    figures.from_runs([tmp_path / "a", tmp_path / "c"], tmp_path / "ac.png")
    assert calls[-1]["law"] is None and calls[-1]["contact"] == "bilateral"
    assert figures.same_design(*(json.loads((tmp_path / f / "summary.json").read_text())["design"]
                                 for f in "ac"))  # only the laws tell them apart
