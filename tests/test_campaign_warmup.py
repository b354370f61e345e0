"""`netforce campaign` on a cold kernel cache: one line says so, and the kernels are compiled once
in the parent (``pipelines.warmup.warm``) before any worker starts, so that no two workers compile
the same kernel; on a warm cache neither happens.  Bad input is reported before any of it."""
import pytest
from typer.testing import CliRunner

from cli.main import app
from pipelines import campaign as C
from pipelines import warmup as W


@pytest.fixture
def spied(monkeypatch):
    calls = []
    monkeypatch.setattr(W, "warm", lambda progress=True, report=0: calls.append("warm") or (0.0, []))
    monkeypatch.setattr(C, "campaign", lambda *a, **k: calls.append("run") or [])
    return calls


@pytest.mark.parametrize("cold, expected", [(True, ["warm", "run"]), (False, ["run"])])
def test_cold_cache_is_compiled_once_before_the_workers(spied, monkeypatch, tmp_path, cold, expected):
    monkeypatch.setattr(W, "cache_is_cold", lambda: cold)
    r = CliRunner().invoke(app, ["campaign", "-o", str(tmp_path / "c")])
    assert r.exit_code == 0, r.output
    assert spied == expected
    assert ("compiling numba kernels" in r.output) == cold


def test_bad_input_comes_before_the_announcement(spied, monkeypatch, tmp_path):
    monkeypatch.setattr(W, "cache_is_cold", lambda: True)
    bad = tmp_path / "bad.yaml"
    bad.write_text("filaments: {count: -3}\n")
    r = CliRunner().invoke(app, ["campaign", str(bad), "-o", str(tmp_path / "c")])
    assert r.exit_code == 2
    assert "filaments.count" in r.output and "compiling" not in r.output
    assert spied == []


def test_the_warmups_scratch_files_are_not_reported_as_checkpoints(monkeypatch):
    """An interrupt after the warm-up names the checkpoints of the run, not the warm-up's files,
    which went with its temporary directory (``cli.errors``: ``checkpoint.last_written``)."""
    from pipelines import assemble, checkpoint, equilibrate, pull

    def writes(stage):
        def stand_in(*a, **k):
            checkpoint.last_written = ("/tmp/warmup-scratch/file.h5", stage)
        return stand_in
    monkeypatch.setattr(assemble, "assemble", writes("assemble"))
    monkeypatch.setattr(equilibrate, "equilibrate", writes("equilibrate"))
    monkeypatch.setattr(pull, "pull", writes("pull"))
    monkeypatch.setattr(W, "_start_helper", lambda jobs: None)
    monkeypatch.setattr(checkpoint, "last_written", ("runs/c/r000/assembled.h5", "assemble"))
    monkeypatch.setattr(checkpoint, "resumed_from", None)
    W.warm(progress=False)
    assert checkpoint.last_written == ("runs/c/r000/assembled.h5", "assemble")
    assert checkpoint.resumed_from is None
