"""Outputs that cannot be written (issue 16, item 2): a bad --out is one line naming the path
and the OS reason, exit 2, before anything runs; a disk that fills while writing is one line,
exit 3, and the result folder stays whole or absent. We run as root, where modes do not stop
a write: unwritable and read-only folders are patched OS calls, and a read-only / tiny tmpfs
in a private mount namespace where ``unshare`` and ``mount`` work."""

from __future__ import annotations

import errno
import io
import os
import shutil
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import pytest

import hyforce_mj as hy
import hyforce_mj.io.output
from hyforce_mj.cli import main

ROOT = Path(__file__).resolve().parents[1]
NOM = str(ROOT / "scenarios" / "paper_nominal.toml")


def _short(tmp: Path) -> str:
    p = tmp / "short.toml"
    p.write_text(Path(NOM).read_text().replace("duration = 10.0", "duration = 2.0"))
    return str(p)


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if not ln.startswith("hyforce: estimate:")]
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    return lines[0]


def _argv(verb: str, sc: str, out: Path) -> list[str]:
    return {
        "run": ["run", sc, "--out", str(out)],
        "sweep": ["sweep", sc, "--ke", "10", "--laws", "hybrid", "--out", str(out),
                  "--no-progress"],
        "montecarlo": ["montecarlo", sc, "--sigma", "0.5", "--runs", "1", "--laws", "hybrid",
                       "--out", str(out), "--no-progress"],
        "video": ["video", sc, "--out", str(out) + ".mp4", "--no-progress"],
    }[verb]


VERBS = ("run", "sweep", "montecarlo", "video")


# ----------------------------------------------------------------------------- bad paths: exit 2
@pytest.mark.parametrize("verb", VERBS)
def test_out_under_a_regular_file(tmp_path: Path, capsys, verb: str) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    out = f / "sub" / "res"
    assert main(_argv(verb, _short(tmp_path), out)) == 2
    line = _one_line(capsys)
    assert line == f"hyforce: error: --out: cannot create {out}{'.mp4' if verb == 'video' else ''}" \
                   f": {f}: Not a directory"
    assert f.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["file",
                                                                                   "short.toml"]


def test_the_dev_full_slip(capsys) -> None:
    assert main(["run", NOM, "--out", "/dev/full/x"]) == 2
    assert _one_line(capsys) == ("hyforce: error: --out: cannot create /dev/full/x: /dev/full: "
                                 "Not a directory")


@pytest.mark.parametrize("verb", ("run", "sweep", "montecarlo"))
def test_out_is_an_existing_file(tmp_path: Path, capsys, verb: str) -> None:
    f = tmp_path / "res"
    f.write_text("keep me")
    assert main(_argv(verb, _short(tmp_path), f)) == 2
    assert _one_line(capsys) == f"hyforce: error: --out: {f}: exists and is not a folder"
    assert f.read_text() == "keep me"


@pytest.mark.parametrize("code", [errno.EACCES, errno.EROFS])
@pytest.mark.parametrize("verb", VERBS)
def test_unwritable_or_read_only_folder(tmp_path: Path, capsys, monkeypatch, verb: str,
                                        code: int) -> None:
    """Creating a file in the folder fails (as a non-root user in a 0555 folder, or on a
    read-only file system): patched, since root ignores modes."""
    ro = tmp_path / "ro"
    ro.mkdir()
    sc = _short(tmp_path)
    import tempfile

    real = tempfile.mkstemp

    def mkstemp(*a: Any, dir: Any = None, **k: Any) -> Any:  # noqa: A002 - mkstemp's name
        if dir is not None and Path(dir).resolve().is_relative_to(ro):
            raise OSError(code, os.strerror(code), str(dir))
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    out = ro / "res"
    assert main(_argv(verb, sc, out)) == 2
    suffix = ".mp4" if verb == "video" else ""
    assert _one_line(capsys) == (f"hyforce: error: --out: cannot write {out}{suffix}: {ro}: "
                                 f"{os.strerror(code)}")
    assert list(ro.iterdir()) == []


# ----------------------------------------------------------------------------- disk full: exit 3
class _FullDisk(io.TextIOWrapper):
    """A text file that fails with ENOSPC once ``room`` characters have been written."""

    room = 50_000

    def write(self, s: str) -> int:
        if self.tell() + len(s) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(s)


def _full_open(file: Any, mode: str = "r", *a: Any, **k: Any) -> Any:
    if "w" in mode and str(file).endswith("trajectory.csv"):
        return _FullDisk(open(file, "wb"), encoding=k.get("encoding", "utf-8"))  # noqa: SIM115
    return open(file, mode, *a, **k)  # noqa: SIM115


def test_disk_fills_while_writing_the_run_folder(tmp_path: Path, capsys, monkeypatch) -> None:
    sc = _short(tmp_path)
    out = tmp_path / "res"
    monkeypatch.setattr(hyforce_mj.io.output, "open", _full_open, raising=False)
    assert main(["run", sc, "--out", str(out)]) == 3
    assert _one_line(capsys) == (f"hyforce: error: cannot write {out}/trajectory.csv: No space "
                                 f"left on device; {out} left as it was")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.toml"]  # no half folder, no temp


@pytest.mark.slow
def test_disk_full_keeps_the_previous_folder_whole(tmp_path: Path, capsys, monkeypatch) -> None:
    sc = _short(tmp_path)
    out = tmp_path / "res"
    assert main(["run", sc, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    monkeypatch.setattr(hyforce_mj.io.output, "open", _full_open, raising=False)
    assert main(["run", sc, "--out", str(out)]) == 3
    assert "No space left on device" in _one_line(capsys)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res", "short.toml"]


def test_write_run_raises_output_error(tmp_path: Path, monkeypatch) -> None:
    res = hy.run(_short(tmp_path))
    monkeypatch.setattr(hyforce_mj.io.output, "open", _full_open, raising=False)
    with pytest.raises(hy.OutputError) as e:
        hy.write_run(res, tmp_path / "r")
    assert e.value.path == str(tmp_path / "r" / "trajectory.csv")
    assert e.value.reason == "No space left on device" and not (tmp_path / "r").exists()


def test_disk_fills_while_journaling_a_study(tmp_path: Path, capsys, monkeypatch) -> None:
    import hyforce_mj.studies.journal as ex

    def write(fd: int, data: bytes) -> int:
        if b'"type":"record"' in data:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return os.write(fd, data)

    monkeypatch.setattr(ex, "os", types.SimpleNamespace(**{**vars(os), "write": write}))
    out = tmp_path / "mc"
    argv = _argv("montecarlo", _short(tmp_path), out) + ["--workers", "1"]
    assert main(argv) == 3
    assert _one_line(capsys) == (f"hyforce: error: cannot write {out}/journal.jsonl: No space "
                                 "left on device")
    assert sorted(p.name for p in out.iterdir()) == [".hyforce-files.json", "journal.jsonl"]
    monkeypatch.undo()
    assert main(argv) == 0  # the same command resumes once there is room
    assert (out / "montecarlo.csv").is_file()


# ----------------------------------------------------------------------------- real file systems
def _namespace() -> bool:
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return False
    r = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                       capture_output=True)
    return r.returncode == 0


needs_mount = pytest.mark.skipif(not _namespace(), reason="needs unshare -m and mount "
                                                          "(root in a private mount namespace)")


def _in_tmpfs(tmp: Path, opts: str, argv: list[str]) -> subprocess.CompletedProcess[str]:
    """Run ``hyforce argv`` with a tmpfs (``opts``) mounted at tmp/mnt, in a private mount
    namespace (the mount disappears with the process)."""
    mnt = tmp / "mnt"
    mnt.mkdir()
    cmd = " ".join([f"mount -t tmpfs -o {opts} tmpfs {mnt} && exec", sys.executable, "-m",
                    "hyforce_mj.cli", *argv])
    return subprocess.run(["unshare", "-m", "sh", "-c", cmd], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


@needs_mount
def test_read_only_tmpfs(tmp_path: Path) -> None:
    out = tmp_path / "mnt" / "res"
    r = _in_tmpfs(tmp_path, "ro,size=1m", ["run", NOM, "--out", str(out)])
    assert r.returncode == 2 and r.stderr == (f"hyforce: error: --out: cannot write {out}: "
                                              f"{out.parent}: Read-only file system\n")


@needs_mount
def test_tiny_tmpfs_is_refused_by_the_estimate(tmp_path: Path) -> None:
    """paper_nominal writes ~0.96 MB (estimate 1.06 MB): a 64 kB file system cannot hold it."""
    out = tmp_path / "mnt" / "res"
    r = _in_tmpfs(tmp_path, "size=64k", ["run", NOM, "--out", str(out)])
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith(f"hyforce: error: --out: {out}: would write ~1.1 MB, "
                               f"{out.parent} has ") and r.stderr.endswith(" kB free\n")


@pytest.mark.parametrize("argv", [
    ["compare", NOM, "--out"], ["calibrate", "--ke", "10", "--be", "0.3", "--out"],
    ["figures", "--out"], ["slide", str(ROOT / "scenarios" / "arm_slide_static.toml"), "--out"],
], ids=["compare", "calibrate", "figures", "slide"])
def test_other_verbs_check_out_before_working(tmp_path: Path, capsys, argv: list[str]) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    assert main([*argv, str(f / "o")]) == 2
    assert _one_line(capsys) == f"hyforce: error: --out: cannot create {f / 'o'}: {f}: Not a directory"
