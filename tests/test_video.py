"""hyforce video: decodable MP4 of the requested size and frame count, overlay, atomicity."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as iio
import numpy as np
import pytest

import hyforce_mj as hy
from hyforce_mj.cli import main
from hyforce_mj.viz.overlay import MODE_RGB, Overlay
from hyforce_mj.viz.video import PRESET_NAMES, VideoOptions, VideoResult, export

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper_nominal.toml"
W, H, FPS, DUR = 320, 240, 20.0, 2.0


@pytest.fixture(scope="module")
def film(tmp_path_factory: pytest.TempPathFactory) -> tuple[VideoResult, list[np.ndarray]]:
    out = tmp_path_factory.mktemp("video") / "nominal.mp4"
    res = hy.video(NOMINAL, out, hy.VideoOptions("fast", W, H, FPS, DUR))
    frames = [np.asarray(f) for f in iio.get_reader(out)]
    return res, frames


@pytest.mark.slow
def test_frame_count_and_size(film: tuple[VideoResult, list[np.ndarray]]) -> None:
    res, frames = film
    # frames at t = k/fps, k = 0 .. round(duration*fps) - 1 (t = 0 included, t = duration not)
    assert res.frames == round(DUR * FPS) == 40
    assert len(frames) == 40
    assert all(f.shape == (H, W, 3) for f in frames)
    assert not list(res.path.parent.glob(".*partial*"))


@pytest.mark.slow
def test_frames_not_blank_and_move(film: tuple[VideoResult, list[np.ndarray]]) -> None:
    res, frames = film
    first, last = frames[0].astype(float), frames[-1].astype(float)
    assert first.std() > 20.0  # a scene, not a flat colour
    t_sw = res.switch_times[0]
    k = int(np.ceil((t_sw + 0.3) * FPS))  # well into contact
    diff = np.abs(frames[k].astype(float) - first).mean(axis=2)
    assert (diff > 40).mean() > 0.01  # the block moved, the pad changed colour, the chart grew
    assert np.abs(last - first).mean() > 2.0


def _badge(frame: np.ndarray) -> np.ndarray:
    sc = hy.load(NOMINAL)
    x0, y0, x1, y1 = Overlay(sc, W, H, DUR).badge_probe()
    return frame[y0:y1, x0:x1].reshape(-1, 3).astype(float).mean(axis=0)


@pytest.mark.slow
def test_mode_badge_colour(film: tuple[VideoResult, list[np.ndarray]]) -> None:
    res, frames = film
    assert len(res.switch_times) == 1
    t_sw = res.switch_times[0]  # 0.730 s: position -> force (the run summary's switch_times)
    before = _badge(frames[int(np.floor(t_sw * FPS)) - 1])
    after = _badge(frames[int(np.ceil(t_sw * FPS)) + 1])
    blue, red = np.array(MODE_RGB[0]), np.array(MODE_RGB[1])
    assert np.abs(before - blue).max() < 25, before
    assert np.abs(after - red).max() < 25, after


@pytest.mark.slow
def test_failed_render_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "f.mp4"
    out.write_bytes(b"old")  # a previous film (not ours: force) survives a failed render untouched
    calls = {"n": 0}
    orig = Overlay.draw

    def boom(self: Overlay, *a: object) -> np.ndarray:
        calls["n"] += 1
        if calls["n"] > 5:
            raise RuntimeError("injected failure")
        return orig(self, *a)

    monkeypatch.setattr(Overlay, "draw", boom)
    with pytest.raises(RuntimeError, match="injected"):
        export(NOMINAL, out, VideoOptions("fast", 64, 48, 10.0, 2.0), force=True)
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.mp4"]


@pytest.mark.slow
def test_killed_render_leaves_no_output(tmp_path: Path) -> None:
    out = tmp_path / "k.mp4"
    code = (f"import hyforce_mj as hy; hy.video({str(NOMINAL)!r}, {str(out)!r}, "
            "hy.VideoOptions('fast', 64, 48, 30.0, 60.0))")
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        deadline = time.time() + 300  # imports + model build: seconds, minutes under load
        while not list(tmp_path.glob(".k.partial*")) and time.time() < deadline:
            time.sleep(0.1)
        assert list(tmp_path.glob(".k.partial*")), "render never started"
        time.sleep(0.3)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not out.exists()


@pytest.mark.parametrize(("kw", "field"), [
    ({"preset": "ugly"}, "video.preset"),
    ({"width": 8}, "video.width"),
    ({"height": 15}, "video.height"),
    ({"width": 321}, "video.width"),
    ({"fps": 0.0}, "video.fps"),
    ({"duration": -1.0}, "video.duration"),
])
def test_bad_options(kw: dict[str, object], field: str) -> None:
    with pytest.raises(hy.InputError) as e:
        hy.VideoOptions(**kw)  # type: ignore[arg-type]
    assert e.value.field == field


def test_preset_names_are_the_scenes() -> None:
    from hyforce_mj.viz.scene import PRESETS

    assert PRESET_NAMES == tuple(PRESETS)


def test_bad_paths(tmp_path: Path) -> None:
    with pytest.raises(hy.InputError) as e:
        hy.video(tmp_path / "missing.toml", tmp_path / "x.mp4")
    assert e.value.field == str(tmp_path / "missing.toml") and "no such file" in e.value.message
    with pytest.raises(hy.InputError) as e:
        hy.video(NOMINAL, tmp_path / "x.avi")
    assert e.value.field == "video.out"
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["video", str(NOMINAL), "--out", str(tmp_path / "c.mp4"), "--width", "64",
                 "--height", "48", "--fps", "10", "--duration", "0.5", "--no-progress"]) == 0
    # the film's cost, said before it starts (issue 16): 0.5 s at 1 ms, 0.5 s x 10 fps
    assert capsys.readouterr().err == "hyforce: estimate: 1 run, 501 rows, 0 physics steps, 5 frames\n"
    assert main(["video", str(NOMINAL), "--out", str(tmp_path / "d.mp4"), "--width", "65"]) == 2
    assert capsys.readouterr().err == "hyforce: error: --width: must be even (H.264 yuv420p), got 65\n"
    assert len([f for f in iio.get_reader(tmp_path / "c.mp4")]) == 5  # noqa: C416 (len hint inf)


def test_overlay_scales_gauge_and_key() -> None:
    """Issue 11 item 14: force ticks and a time axis; a peak above the chart's top grows the
    scale instead of clipping; the normal-distance gauge puts x1 at its linear place between
    the start and 1.6 fd/ke (hand-checked); its marker is drawn there."""
    from hyforce_mj.viz.overlay import _ticks

    sc = hy.load(NOMINAL)  # x1(0) = -1 mm, fd/ke = 0.5 mm, fd = 5 N
    ov = Overlay(sc, 640, 480, 2.0)
    assert _ticks(7.0) == [0.0, 2.5, 5.0] and _ticks(2.0) == [0.0, 1.0, 2.0]
    assert ov.fmax == pytest.approx(1.4 * 5.0)
    img = np.zeros((480, 640, 3), np.uint8)
    ov.draw(img, 0.5, 1, 6.8)
    _, top, _, bottom = ov.plot_box()
    assert ov._y(6.8) > top  # 6.8 N inside the 7 N chart
    ov.draw(img, 0.6, 1, 9.0)  # past the top: the scale grows
    assert ov.fmax == pytest.approx(1.25 * 9.0) and ov._y(9.0) > top
    assert ov._y(0.0) == bottom
    _, y0, _, y1 = ov.gauge_box()
    g_top, g_bottom = y0 + ov.fs + 2, y1 - ov.fs - 2
    assert ov.gauge_y(-1.0) == g_top and ov.gauge_y(0.8) == g_bottom
    assert ov.gauge_y(0.0) == pytest.approx(g_top + (g_bottom - g_top) / 1.8)
    frame = ov.draw(img, 0.7, 0, 0.0, x1=-0.5)
    gx0, _, gx1, _ = ov.gauge_box()
    row = int(round(ov.gauge_y(-0.5)))
    assert tuple(frame[row, (gx0 + gx1) // 2]) == (255, 210, 60)  # the marker at x1 = -0.5


LAW_GUARDED = ROOT / "scenarios" / "law_guarded.toml"  # reduced kind: approach, hold (fc >= 5 N)


def _softland_overlay() -> Overlay:
    from test_figures import _softland

    return Overlay(_softland(), 640, 480, 10.0)


def test_overlay_draws_the_laws_own_thresholds() -> None:
    """Issue 25 item 7: an affine law's chart has fd and each guard's force level (in the
    colour of the mode it jumps to), no gamma label at 0 N; the discontinuous law (it
    switches on x1) has fd only; the hybrid law fd, gamma2, gamma1 as before."""
    ov = _softland_overlay()
    blue, red = MODE_RGB[0], MODE_RGB[1]
    land = ov.mode_rgb(1)
    assert [(lv, col, name) for lv, col, name, _ in ov.lines] == [
        (5.0, (60, 200, 60), "fd"), (0.5, land, ""), (4.0, red, ""), (0.1, ov.mode_rgb(3), "")]
    assert [lab for *_, lab in ov.lines[1:]] == [
        "approach→land: fc ≥ 0.5 N", "land→force: fc ≥ 4 N", "force→retract: fc ≤ 0.1 N"]
    assert ov.fmax == pytest.approx(1.4 * 5.0)
    frame = ov.draw(np.zeros((480, 640, 3), np.uint8), 1.0, 0, 0.0)
    px0, _, px1, _ = ov.plot_box()
    row = frame[int(round(ov._y(4.0))), px0:px1].astype(int)
    assert (np.abs(row - np.array(red)).max(axis=1) < 3).sum() > 0.3 * (px1 - px0)  # dashed
    x0, y0, x1, y1 = ov.badge_probe()
    assert tuple(frame[(y0 + y1) // 2, (x0 + x1) // 2]) == blue  # approach: blue, by name
    disc = Overlay(hy.load(ROOT / "scenarios" / "discontinuous_bounce.toml"), 640, 480, 2.0)
    assert [name for _, _, name, _ in disc.lines] == ["fd"]
    nom = Overlay(hy.load(NOMINAL), 640, 480, 2.0)
    c = hy.load(NOMINAL).controller
    assert [(lv, name) for lv, _, name, _ in nom.lines] == [(5.0, "fd"), (c.gamma2, "γ2"),
                                                            (c.gamma1, "γ1")]
    assert nom.mode_rgbs == [blue, red]


def test_mode_colours_by_name_across_laws() -> None:
    """The same mode name has the same badge colour in every law ("force" red in the paper's
    law and in a three-mode one; "approach" blue like "position")."""
    ov, guarded = _softland_overlay(), Overlay(hy.load(LAW_GUARDED), 64, 48, 1.0)
    assert ov.mode_rgb(0) == guarded.mode_rgb(0) == MODE_RGB[0]  # approach
    assert ov.mode_rgb(2) == MODE_RGB[1]  # force
    assert guarded.mode_rgb(1) not in (MODE_RGB[0], MODE_RGB[1])  # hold: neither
    assert guarded.mode_text(1) == "HOLD"


@pytest.mark.slow
def test_plant_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--plant arm films a reduced-kind scenario on the arm (the default [arm], unilateral
    contact, said in a note); plant="reduced" films an arm scenario in the 1-D view; a bad
    plant is refused naming the field."""
    assert main(["video", str(LAW_GUARDED), "--plant", "arm", "--out", str(tmp_path / "a.mp4"),
                 "--width", "64", "--height", "48", "--fps", "10", "--duration", "0.3",
                 "--no-progress"]) == 0
    out, err = capsys.readouterr()
    assert "(0.3 s, arm plant)" in out and "3 frames 64x48" in out
    assert ("hyforce: note: plant.contact: 'bilateral' runs as 'unilateral' on the arm "
            "(MuJoCo's contact cannot pull)\n") in err
    assert "physics steps" in err and ", 0 physics steps" not in err  # the arm's estimate
    assert len([f for f in iio.get_reader(tmp_path / "a.mp4")]) == 3  # noqa: C416
    r = export(ROOT / "scenarios" / "arm_nominal.toml", tmp_path / "r.mp4",
               VideoOptions("fast", 64, 48, 10.0, 0.2), plant="reduced")
    assert r.plant == "reduced" and r.frames == 2
    with pytest.raises(hy.InputError) as e:
        export(NOMINAL, tmp_path / "x.mp4", plant="robot")
    assert e.value.field == "plant"
