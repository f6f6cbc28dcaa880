"""The command line's own contract: the overview, --version, --debug anywhere, --help with
defaults and an example for every verb, flags reported for domain fields (issue 11, 2/8/9)."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

import hyforce_mj as hy
from hyforce_mj.cli import VERBS, build_parser, main

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "scenarios" / "paper_nominal.toml"
NAMES = [v.NAME for v in VERBS]


def test_bare_and_version_print_the_verbs(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2  # no verb: a usage error (exit 2), but it tells what there is
    bare = capsys.readouterr()
    assert main(["--version"]) == 0
    ver = capsys.readouterr()
    assert bare.out == ver.out and bare.err == ver.err == ""
    lines = ver.out.splitlines()
    assert lines[0].startswith(f"hyforce {hy.__version__}: ")
    listed = [ln.split()[0] for ln in lines if ln.startswith("  ")]
    assert listed == NAMES == ["design", "run", "compare", "engines", "calibrate", "solref",
                               "setup", "sweep", "montecarlo", "basin", "slide", "video",
                               "figures", "plot", "laws", "contact-models", "robots"]
    width = max(len(v.NAME) for v in VERBS)
    for v in VERBS:  # one line each, the verb's summary
        assert f"  {v.NAME:<{width}}  {v.SUMMARY}" in lines


@pytest.mark.slow
def test_console_entry_points() -> None:
    for cmd in ([sys.executable, "-m", "hyforce_mj.cli", "--version"],):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and r.stdout.startswith("hyforce "), r.stderr


@pytest.mark.slow
def test_debug_after_the_verb(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[environment]\nke = -1.0\n")
    assert main(["run", str(bad)]) == 2  # without --debug: one line
    assert capsys.readouterr().err.count("\n") == 1
    for argv in (["run", str(bad), "--debug"], ["--debug", "run", str(bad)]):
        assert main(argv) == 2  # the same exit code with the traceback
        err = capsys.readouterr().err
        assert err.startswith("Traceback (most recent call last):")
        assert "hyforce_mj.errors.ScenarioError: environment.ke: " in err
        assert err.splitlines()[-1].startswith("hyforce: error: environment.ke: ")
    assert main(["run", str(NOMINAL), "--out", str(tmp_path / "o"), "--debug"]) == 0


@pytest.mark.slow
@pytest.mark.parametrize("debug", [[], ["--debug"]], ids=["plain", "debug"])
def test_exit_code_does_not_depend_on_debug(tmp_path: Path, debug: list[str]) -> None:
    """A missing scenario file: exit 2 with or without --debug (which adds the traceback)."""
    missing = [sys.executable, "-m", "hyforce_mj.cli", "run", str(tmp_path / "missing.toml")]
    r = subprocess.run(missing + debug, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines()[-1].startswith(f"hyforce: error: {tmp_path / 'missing.toml'}: "
                                                "no such file")
    assert ("Traceback (most recent call last):" in r.stderr) == bool(debug)
    assert main(["run", str(NOMINAL), "--out", str(tmp_path / "o"), *debug]) == 0


@pytest.mark.slow
@pytest.mark.parametrize("debug", [[], ["--debug"]], ids=["plain", "debug"])
def test_closed_stdout_ends_quietly(tmp_path: Path, debug: list[str]) -> None:
    """``hyforce run ... --json | head`` with the reader gone before the JSON is written:
    exit 141 (128 + SIGPIPE), nothing on stderr (the traceback only with --debug), the
    results still written."""
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-m", "hyforce_mj.cli", "run", str(NOMINAL),
                          "--json", "--out", str(out), *debug],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stderr is not None
    p.stdout.close()  # the reader is gone before anything is printed
    err = p.stderr.read()
    assert p.wait(timeout=120) == 141, err
    if debug:
        assert err.startswith("Traceback") and err.rstrip().endswith(
            "BrokenPipeError: [Errno 32] Broken pipe"), err
    else:
        assert err == ""
    assert (out / "summary.json").is_file()


def _help(name: str) -> str:
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name].format_help()


@pytest.mark.parametrize("verb", VERBS, ids=NAMES)
def test_help_shows_defaults_and_an_example(verb) -> None:
    text = _help(verb.NAME)
    assert f"example:\n  {verb.EXAMPLE}" in text and verb.EXAMPLE.startswith(f"hyforce {verb.NAME}")
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    flat = " ".join(text.split())
    for a in sub.choices[verb.NAME]._actions:
        if a.option_strings and a.dest not in ("help", "debug"):
            assert a.help, (verb.NAME, a.dest)  # every option says what it is
            if a.default not in (None, False, argparse.SUPPRESS) and "default" not in a.help:
                d = a.default
                def one(v: object) -> str:
                    return f"{v:g}" if isinstance(v, float) else str(v)

                shown = ",".join(map(one, d)) if isinstance(d, tuple) else one(d)
                assert f"(default: {shown})" in flat, (verb.NAME, a.dest)


def test_help_texts_name_the_defaults() -> None:
    flat = {n: " ".join(_help(n).split()) for n in NAMES}
    assert "--kp KP position gain [1/s^2] (default: 2)" in flat["design"]
    assert "--p1 P1 P_f eigenvalue p1 (> p2) (default: 2)" in flat["design"]
    assert "--p2 P2 P_f eigenvalue p2 (default: 0.005)" in flat["design"]
    assert "(default: the middle B/A of its admissible interval, where V_F decreases)" in flat["design"]
    assert "--width WIDTH frame width [px] (default: 640)" in flat["video"]
    assert "--fps FPS frames per simulated second (default: 30)" in flat["video"]
    assert "--workers WORKERS processes (default: all cores)" in flat["sweep"]
    assert "(default: 0.001)" in flat["sweep"] and "(default: hybrid,threshold)" in flat["montecarlo"]
    assert "--duration DURATION simulated time [s] (default: the scenario's run.duration)" in \
        flat["compare"]
    assert "scenario scenario TOML file" in flat["compare"]


@pytest.mark.parametrize("verb", VERBS, ids=NAMES)
def test_field_maps_point_at_real_flags(verb) -> None:
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    flags = {s for a in sub.choices[verb.NAME]._actions for s in a.option_strings}
    assert set(verb.FLAGS.values()) <= flags


def test_domain_field_reported_as_the_flag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "--ke", "10", "--be", "0.3", "--robot", "kuka"]) == 2
    from hyforce_mj.scenario.arm import ROBOT_NAMES

    assert capsys.readouterr().err == ("hyforce: error: --robot: unknown robot 'kuka'; valid: "
                                       f"{', '.join(ROBOT_NAMES)}, or your own (arm.urdf / "
                                       "arm.mjcf)\n")
    assert main(["video", str(NOMINAL), "--out", str(tmp_path / "x.avi")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hyforce: error: --out: must end in .mp4") and err.count("\n") == 1
    assert not list(tmp_path.iterdir())
