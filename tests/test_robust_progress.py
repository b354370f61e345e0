"""Long waits are not silent: the equilibration and every pull level show the Newton solve in
progress (stage, step or level, iterations, residual, elapsed time) on one updating stderr line;
``-q`` prints nothing.  beamfem reports through ``beamfem.newton.observe`` callbacks only."""
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from beamfem import newton
from cli.main import app
from pipelines.assemble import Progress

DATA = Path(__file__).resolve().parent / "data" / "format0"
LEVELS = Path(__file__).resolve().parent / "data" / "levels_123.yaml"


@pytest.fixture
def run(tmp_path, monkeypatch):
    monkeypatch.setattr(Progress, "LIVE_S", 0.0)  # every iterate shown
    shutil.copy(DATA / "assembled.h5", tmp_path)
    return tmp_path


@pytest.mark.parametrize("args, label", [(["equilibrate", "{d}"], "equilibrate (static) step 1/400 running: newton 1 "),
                                         (["equilibrate", "{d}", "-m", "damped", "-c", "{damped}"],
                                          "equilibrate (damped) step 1/2 running: newton 1 "),
                                         (["pull", "{d}", "-d", "+t", "-c", str(LEVELS)], "pull +t step 3/3 running: newton 1 ")])
def test_live_newton_line_and_quiet(run, args, label):
    (run / "damped.yaml").write_text("equilibrate: {time: 0.02, dt: 0.01}\n")
    if args[0] == "pull":
        shutil.copy(DATA / "equilibrated.h5", run)
    argv = [a.format(d=run, damped=run / "damped.yaml") for a in args]
    res = CliRunner().invoke(app, argv + ["--force"])
    assert res.exit_code == 0, res.output
    shown = res.stderr.split("\r")
    assert any(x.startswith(label) and "residual" in x and "target" in x and "wall" in x for x in shown), shown[:5]
    assert all("\n" not in x.rstrip("\n") for x in shown if "running" in x)  # updates of one line
    res = CliRunner().invoke(app, argv + ["--force", "-q"])
    assert res.exit_code == 0 and res.stderr == ""
    assert newton._observers == []  # the callback is removed after the stage


def test_a_cold_kernel_cache_is_announced(tmp_path):
    """An empty NUMBA_CACHE_DIR (a fresh install): the stages say they will compile, and how long."""
    import os
    import subprocess
    import sys
    code = "from pipelines.warmup import announce; import sys; sys.exit(0 if announce(True) else 3)"
    res = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1], capture_output=True,
                         text=True, env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)))
    assert res.returncode == 0, res.stderr
    assert res.stderr.startswith("compiling numba kernels (first run only: ~") and "netforce warmup" in res.stderr
