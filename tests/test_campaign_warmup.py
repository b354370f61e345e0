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
