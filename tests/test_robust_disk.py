"""A full disk or an output folder that cannot be written: one clear line, exit 1, every earlier
checkpoint intact and no ``.tmp`` left.

The full disk is a stubbed write (``checkpoint._write_bytes`` writes half the file, then raises
OSError(ENOSPC)) and, where the test may mount one (root), a real 200 kB tmpfs; the unwritable
folder a stubbed EACCES and an output path under a regular file (chmod does not stop root)."""
import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.main import app
from pipelines import checkpoint

DATA = Path(__file__).resolve().parent / "data" / "format0"
ROOT = Path(__file__).resolve().parents[1]


def failing_write(monkeypatch, at_call, code):
    monkeypatch.setenv(checkpoint.INTERVAL_ENV, "0")  # a partial after every level
    real, calls = checkpoint._write_bytes, []

    def write(path, data):
        calls.append(path)
        if len(calls) == at_call:
            with open(path, "wb") as fh:
                fh.write(data[:len(data) // 2])
            raise OSError(code, os.strerror(code))
        real(path, data)
    monkeypatch.setattr(checkpoint, "_write_bytes", write)


LEVELS = ROOT / "tests" / "data" / "levels_123.yaml"  # pull: {levels: [1.0, 2.0, 3.0]}


def pull_in(d):
    return CliRunner().invoke(app, ["pull", str(d), "-d", "+t", "-c", str(LEVELS), "-q"])


def check_failed_cleanly(res, d, words, levels_kept):
    assert res.exit_code == 1, (res.output, res.exception)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), res.stderr
    assert not list(d.glob("*.tmp")) and not (d / "pull_+t.h5").exists()
    assert (d / "equilibrated.h5").read_bytes() == (DATA / "equilibrated.h5").read_bytes()
    attrs, _ = checkpoint.read(d / "pull_+t.partial.h5", "pull-partial")
    assert attrs["levels_done"] == levels_kept


def test_disk_full_during_a_level_checkpoint(tmp_path, monkeypatch):
    shutil.copy(DATA / "equilibrated.h5", tmp_path)
    failing_write(monkeypatch, 2, errno.ENOSPC)
    res = pull_in(tmp_path)
    check_failed_cleanly(res, tmp_path, ("the disk is full", "pull_+t.partial.h5.tmp", "earlier checkpoints are intact"), 1)
    monkeypatch.undo()  # space again: the pull resumes after the kept level and finishes
    res = pull_in(tmp_path)
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "pull_+t.partial.h5").exists()
    assert checkpoint.read(tmp_path / "pull_+t.h5", "pull")[1]["levels"]["force_pN"].tolist() == [1.0, 2.0, 3.0]


def test_permission_denied_on_the_final_file(tmp_path, monkeypatch):
    shutil.copy(DATA / "equilibrated.h5", tmp_path)
    failing_write(monkeypatch, 4, errno.EACCES)  # three level checkpoints, then the final file
    check_failed_cleanly(pull_in(tmp_path), tmp_path, ("permission denied", "pull_+t.h5.tmp"), 3)


def test_output_folder_that_cannot_be_made(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    res = CliRunner().invoke(app, ["assemble", str(ROOT / "configs" / "tiny.yaml"), "-o", str(tmp_path / "file" / "run"), "-q"])
    assert res.exit_code == 1, (res.output, res.exception)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "file/run" in lines[0] and lines[0].startswith("error: "), res.stderr


@pytest.fixture
def small_disk(tmp_path):
    d = tmp_path / "small"
    d.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(d)], capture_output=True).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root)")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], check=True)


def test_a_real_full_disk(small_disk):
    """equilibrated.h5 (95 kB) and one level checkpoint (43 kB) fit in 200 kB, the second does not."""
    shutil.copy(DATA / "equilibrated.h5", small_disk)
    res = subprocess.run([sys.executable, "-m", "cli.main", "pull", str(small_disk), "-d", "+t", "-q", "-c", str(LEVELS)],
                         cwd=ROOT, capture_output=True, text=True, env={**os.environ, checkpoint.INTERVAL_ENV: "0"})
    assert res.returncode == 1, res.stderr
    assert res.stderr.strip().count("\n") == 0 and "the disk is full" in res.stderr, res.stderr
    attrs, _ = checkpoint.read(small_disk / "pull_+t.partial.h5", "pull-partial")
    assert attrs["levels_done"] >= 1 and not list(small_disk.glob("*.tmp"))


def test_level_checkpoints_wait_for_the_interval(tmp_path, monkeypatch):
    """With the default interval a three-level tiny pull writes no partial, only its final file;
    with the interval 0 one partial after every level, then the final file."""
    written = []
    real = checkpoint._write_bytes
    monkeypatch.setattr(checkpoint, "_write_bytes", lambda path, data: (written.append(Path(path).name), real(path, data)))
    for interval, expected in (("60", ["pull_+t.h5.tmp"]), ("0", ["pull_+t.partial.h5.tmp"] * 3 + ["pull_+t.h5.tmp"])):
        d = tmp_path / interval
        d.mkdir()
        shutil.copy(DATA / "equilibrated.h5", d)
        monkeypatch.setenv(checkpoint.INTERVAL_ENV, interval)
        written.clear()
        assert pull_in(d).exit_code == 0
        assert written == expected
