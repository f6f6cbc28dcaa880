"""``--out`` never deletes or replaces what hyforce did not write (issue 25, item 1).

For every verb that takes ``--out`` (run, laws, sweep, montecarlo, basin, figures, slide,
compare, calibrate, video), with a folder holding a user's file and subfolder, before and
after: refused in one line (exit 2) and nothing written without ``--force``; with it, the
results beside the user's files, which are byte for byte as before; a rerun replaces only
hyforce's own files; a user's file where a result would go is never replaced. ``.``, ``..``,
the home folder and ``/``: handled safely or refused by name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from hyforce_mj.cli import main
from hyforce_mj.errors import InputError
from hyforce_mj.io.outfolder import MANIFEST, claim, ours, writing

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = str(ROOT / "scenarios" / "paper_nominal.toml")
ARM = str(ROOT / "scenarios" / "arm_nominal.toml")
SLIDE = str(ROOT / "scenarios" / "arm_slide_v20_mu0p5.toml")

#: verb -> (argv without --out, the result files it writes in the folder)
FOLDER_VERBS = {
    "run": (["run", NOMINAL], {"summary.json", "trajectory.csv", "jumps.csv", "phase.png",
                               "timeseries.png"}),
    "laws": (["laws", NOMINAL, "--laws", "hybrid"], {"laws.csv", "laws.md", "laws.json",
                                                     "laws.png"}),
    "sweep": (["sweep", NOMINAL, "--ke", "10", "--laws", "hybrid", "--tol", "0.1", "--workers",
               "1", "--quiet"], {"journal.jsonl", "table.csv", "table.md", "table.json"}),
    "montecarlo": (["montecarlo", NOMINAL, "--sigma", "0.5", "--runs", "2", "--laws", "hybrid",
                    "--workers", "1", "--quiet"],
                   {"journal.jsonl", "montecarlo.csv", "montecarlo.md", "montecarlo.json"}),
    "basin": (["basin", NOMINAL, "--x1", "-2:0:2", "--x2", "0:1:2", "--laws", "hybrid",
               "--workers", "1", "--quiet"],
              {"journal.jsonl", "basin.csv", "basin.md", "basin.json", "basin_hybrid.png"}),
    "figures": (["figures", "--quiet"], {"fig7.png", "fig8.png", "fig9.png", "timeseries.png"}),
    "contact-models": (["contact-models", NOMINAL, "--dissipation", "0.06", "--starts",
                        "scenario"], {"contact_models.csv", "contact_models.md",
                                      "contact_models.json", "contact_models.png"}),
}


def _user_folder(p: Path) -> dict[str, bytes]:
    """A user's folder: a file and a subfolder with a file; returns its snapshot."""
    (p / "figs").mkdir(parents=True)
    (p / "paper.tex").write_text("draft\n")
    (p / "figs" / "fig1.pdf").write_bytes(b"%PDF-1.4 mine")
    return _snapshot(p)


def _snapshot(p: Path) -> dict[str, bytes]:
    return {f.relative_to(p).as_posix(): f.read_bytes() for f in sorted(p.rglob("*"))
            if f.is_file()}


def _visible(p: Path) -> set[str]:
    return {f.relative_to(p).as_posix() for f in p.rglob("*")
            if f.is_file() and not f.name.startswith(".hyforce-")}


def _one_line_refusal(err: str, *names: str) -> None:
    assert err.count("\n") == 1 and err.startswith("hyforce: error: --out: "), err
    for n in names:
        assert n in err, (n, err)


@pytest.mark.slow
@pytest.mark.parametrize("verb", list(FOLDER_VERBS))
def test_folder_verbs_keep_a_users_files(verb: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    argv, results = FOLDER_VERBS[verb]
    p = tmp_path / "paper"
    before = _user_folder(p)
    assert main([*argv, "--out", str(p)]) == 2  # refused before any work
    _one_line_refusal(capsys.readouterr().err, "paper.tex", "figs/", "--force")
    assert _snapshot(p) == before  # nothing written, not even the record
    assert main([*argv, "--out", str(p), "--force"]) == 0
    capsys.readouterr()
    assert _visible(p) == set(before) | results
    assert {k: v for k, v in _snapshot(p).items() if k in before} == before
    assert set(ours(p)) == results  # the record lists exactly what hyforce wrote
    # a rerun replaces hyforce's own files only (a study resumes from its journal)
    stamp = {n: (p / n).stat().st_mtime_ns for n in results}
    os.utime(p / "paper.tex", ns=(1, 1))
    assert main([*argv, "--out", str(p), "--force"]) == 0
    capsys.readouterr()
    assert {k: v for k, v in _snapshot(p).items() if k in before} == before
    assert (p / "paper.tex").stat().st_mtime_ns == 1
    assert all((p / n).stat().st_mtime_ns >= stamp[n] for n in results)


@pytest.mark.parametrize("verb", ["run", "laws", "sweep"])
def test_a_users_file_at_a_result_name_is_never_replaced(verb: str, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    argv, results = FOLDER_VERBS[verb]
    name = sorted(results - {"journal.jsonl"})[0]
    p = tmp_path / "o"
    p.mkdir()
    (p / name).write_text("my own file\n")
    before = _snapshot(p)
    assert main([*argv, "--out", str(p)]) == 2  # not ours: refused
    _one_line_refusal(capsys.readouterr().err, name)
    assert main([*argv, "--out", str(p), "--force"]) == 2  # not even with --force
    err = capsys.readouterr().err
    _one_line_refusal(err, f"{name} was not written by hyforce", "move it away")
    assert _snapshot(p) == before


@pytest.mark.slow
def test_an_empty_or_own_folder_needs_no_force(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    argv, results = FOLDER_VERBS["run"]
    (tmp_path / "empty").mkdir()
    assert main([*argv, "--out", str(tmp_path / "empty")]) == 0
    assert main([*argv, "--out", str(tmp_path / "empty")]) == 0  # its own files: replaced
    # results of other verbs in one folder: all hyforce's, no --force needed
    assert main([*FOLDER_VERBS["laws"][0], "--out", str(tmp_path / "empty")]) == 0
    assert _visible(tmp_path / "empty") == results | FOLDER_VERBS["laws"][1]
    # a folder holding result folders of hyforce (each with its record) is hyforce's too
    assert main([*FOLDER_VERBS["laws"][0], "--out", str(tmp_path)]) == 0
    capsys.readouterr()


@pytest.mark.slow
def test_dot_dotdot_home_and_root(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    argv, results = FOLDER_VERBS["run"]
    work = tmp_path / "home" / "me" / "work"
    before = _user_folder(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home" / "me"))
    monkeypatch.chdir(work)
    assert main([*argv, "--out", "."]) == 2  # the working folder holds the user's files
    _one_line_refusal(capsys.readouterr().err, "paper.tex")
    for out, what in (("..", "is your home folder"), ("../..", "an ancestor of the current"),
                      ("~", "is your home folder"), ("/", "the file system's root")):
        assert main([*argv, "--out", os.path.expanduser(out)]) == 2, out
        _one_line_refusal(capsys.readouterr().err, what)
    assert _snapshot(work) == before
    assert main([*argv, "--out", ".", "--force"]) == 0  # handled safely: beside them
    capsys.readouterr()
    assert _visible(work) == set(before) | results
    assert {k: v for k, v in _snapshot(work).items() if k in before} == before
    assert not (tmp_path / "home" / "me" / MANIFEST).exists()


def test_slide_refuses_a_users_folder_before_any_work(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """(the study itself writing beside a user's files: tests/test_arm_slide.py)"""
    p = tmp_path / "paper"
    before = _user_folder(p)
    assert main(["slide", SLIDE, "--speeds", "20", "--mu", "0.2", "--out", str(p)]) == 2
    _one_line_refusal(capsys.readouterr().err, "paper.tex")
    assert _snapshot(p) == before


FILE_VERBS = {  # verb -> argv without --out (each writes one FILE)
    "compare": ["compare", ARM, "--duration", "0.2", "--quiet"],
    "calibrate": ["calibrate", "--ke", "10", "--be", "0.3"],
    "video": ["video", NOMINAL, "--duration", "0.2", "--width", "160", "--height", "120",
              "--quiet"],
}


@pytest.mark.slow
@pytest.mark.parametrize("verb", list(FILE_VERBS))
def test_file_verbs_replace_only_their_own_file(verb: str, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    _file_verb(verb, FILE_VERBS[verb], tmp_path, capsys)


BOX = """<mujoco><option timestep="0.001"/><worldbody>
<geom name="floor" type="plane" size="1 1 0.1"/>
<body name="b" pos="0 0 0.05"><freejoint/><geom name="cube" type="box" size="0.05 0.05 0.05"
 mass="0.5"/></body></worldbody></mujoco>"""


def test_solref_replaces_only_its_own_file(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    model = tmp_path / "box.xml"
    model.write_text(BOX)
    _file_verb("solref", ["solref", str(model), "--geom1", "cube", "--geom2", "floor",
                          "--ke", "10", "--be", "0.3"], tmp_path, capsys)


def _file_verb(verb: str, argv: list[str], tmp_path: Path,
               capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "paper"
    before = _user_folder(p)
    name = "out.mp4" if verb == "video" else "out.json"
    mine = p / name
    mine.write_bytes(b"the user's own file")
    before[name] = mine.read_bytes()
    assert main([*argv, "--out", str(mine)]) == 2  # a file of the user's: refused
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was not written by hyforce" in err and "--force" in err
    assert _snapshot(p) == before
    new = p / f"new{mine.suffix}"
    assert main([*argv, "--out", str(new)]) == 0  # a new file beside the user's: no force
    capsys.readouterr()
    assert _snapshot(p).items() >= before.items() and new.stat().st_size > 0
    assert main([*argv, "--out", str(new)]) == 0  # its own: replaced without --force
    capsys.readouterr()
    assert main([*argv, "--out", str(mine), "--force"]) == 0  # the named file, forced
    capsys.readouterr()
    assert mine.read_bytes() != before[name]
    assert {k: v for k, v in _snapshot(p).items() if k in before and k != name} == \
        {k: v for k, v in before.items() if k != name}
    assert set(ours(p)) == {name, new.name}
    if verb != "video":
        assert json.loads(mine.read_text()) == json.loads(new.read_text()) or verb == "compare"


def test_a_failed_write_leaves_the_folder_as_it_was(tmp_path: Path) -> None:
    p = tmp_path / "o"
    with writing(p, "run.out", "test") as d:
        (d / "a.txt").write_text("1")
    before = _snapshot(p)
    with pytest.raises(RuntimeError), writing(p, "run.out", "test") as d:
        (d / "a.txt").write_text("2")
        (d / "b.txt").write_text("2")
        raise RuntimeError("killed half way")
    assert _snapshot(p) == before and {f.name for f in p.iterdir()} == {"a.txt", MANIFEST}
    with pytest.raises(RuntimeError), writing(tmp_path / "new", "run.out", "test") as d:
        (d / "a.txt").write_text("1")
        raise RuntimeError("killed")
    assert not (tmp_path / "new").exists()  # a folder this call made: gone again


def test_a_killed_writers_stage_is_removed_and_is_not_foreign(tmp_path: Path) -> None:
    p = tmp_path / "o"
    with writing(p, "run.out", "test") as d:
        (d / "a.txt").write_text("1")
    stale = p / ".hyforce-stage.999999999.x.tmp"  # no such pid
    stale.mkdir()
    (stale / "a.txt").write_text("half")
    claim(p, "run.out")  # ours: no --force needed
    with writing(p, "run.out", "test") as d:
        (d / "a.txt").write_text("2")
    assert not stale.exists() and (p / "a.txt").read_text() == "2"


@pytest.mark.slow
def test_python_api_refuses_too(tmp_path: Path) -> None:
    import hyforce_mj as hy

    p = tmp_path / "paper"
    before = _user_folder(p)
    res = hy.run(NOMINAL)
    with pytest.raises(InputError) as e:
        hy.write_run(res, p)
    assert e.value.field == "run.out" and "force=True" in str(e.value)
    assert _snapshot(p) == before
    hy.write_run(res, p, force=True)
    assert {k: v for k, v in _snapshot(p).items() if k in before} == before
