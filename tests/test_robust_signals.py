"""SIGINT and SIGTERM stop a stage cleanly: exit 130 / 143, one line saying what was kept and how
to resume, no traceback; the rerun resumes from the kept checkpoint."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pipelines import checkpoint

ROOT = Path(__file__).resolve().parents[1]


def run_until(d, sig, marker):
    """``netforce assemble configs/tiny.yaml``, sent ``sig`` once ``marker`` (a file) exists."""
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "assemble", "configs/tiny.yaml", "-o", str(d), "-q"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, NETFORCE_CHECKPOINT_WRITE_DELAY="0"),
                            # a shell's background job inherits SIGINT ignored; a user's terminal does not
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while not marker.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.01)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_with_one_line_and_resumes(tmp_path, sig, code):
    partial = tmp_path / "assembling.h5"
    rc, out, err = run_until(tmp_path, sig, partial)
    assert rc == code, err
    assert "Traceback" not in err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    name = "SIGINT" if sig == signal.SIGINT else "SIGTERM"
    assert lines[0].startswith(f"interrupted ({name}): last checkpoint written: {partial}")
    assert "run the same command again to resume" in lines[0]
    attrs, _ = checkpoint.read(partial, "assemble-partial")  # what the message says was kept is intact
    assert attrs["step"] >= 10
    assert not (tmp_path / "assembling.h5.tmp").exists()


def test_sigterm_stops_a_campaign_and_its_workers(tmp_path):
    """SIGTERM to ``netforce campaign`` while a worker assembles: the campaign exits 143 within
    seconds with one line, and no worker process is left running its task."""
    out = tmp_path / "camp"
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "campaign", "-o", str(out), "-j", "1", "-n", "1",
                             "-q"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.monotonic()
    while not list(out.glob("**/assembling.h5")) and proc.poll() is None and time.monotonic() - t0 < 300:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    children = [int(p) for p in Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and "interrupted (SIGTERM)" in err
    time.sleep(1.0)
    alive = [c for c in children if Path(f"/proc/{c}").exists() and "Z" not in Path(f"/proc/{c}/stat").read_text().split()[2]]
    assert not alive, f"worker processes {alive} still run after the campaign stopped"


def test_a_resumed_run_interrupted_before_its_first_write_names_the_partial(monkeypatch, tmp_path):
    from cli.errors import _interrupted_line
    from pipelines import checkpoint
    monkeypatch.setattr(checkpoint, "last_written", None)
    monkeypatch.setattr(checkpoint, "resumed_from", None)
    assert "no checkpoint written by this run;" in _interrupted_line(KeyboardInterrupt())[1] + ";"
    checkpoint.note_resumed(tmp_path / "equilibrating.h5", "equilibrate-partial")
    line = _interrupted_line(KeyboardInterrupt())[1]
    assert f"the partial it resumed from is kept: {tmp_path / 'equilibrating.h5'} (equilibrate-partial)" in line
    monkeypatch.setattr(checkpoint, "last_written", (tmp_path / "equilibrating.h5", "equilibrate-partial"))
    assert "last checkpoint written" in _interrupted_line(KeyboardInterrupt())[1]


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the dropped raise, on purpose
def test_an_interrupt_dropped_inside_a_finalizer_is_raised_once_the_checkpoint_is_written(tmp_path):
    """Python prints and drops an exception raised in a finalizer (h5py's object registry cleans
    up inside a checkpoint write): the CLI's handler records the interrupt, and ``write`` raises
    it again once its file is in place, so the stage stops with the written file named; the
    CLI's context clears it."""
    import gc
    import weakref

    from cli import errors

    class Held:
        pass
    held = Held()
    # the handler's raise lands inside a finalizer, as a signal can: Python drops it
    weakref.finalize(held, lambda: errors._raise_interrupt(signal.SIGINT, None))
    del held
    gc.collect()
    assert checkpoint.pending_interrupt is KeyboardInterrupt
    path = tmp_path / "x.h5"
    with pytest.raises(KeyboardInterrupt):
        checkpoint.write(path, "test", {"g": {"a": (np.zeros(2), "1")}})
    assert path.exists() and checkpoint.last_written == (path, "test")  # the file is in place
    import typer
    checkpoint.pending_interrupt = KeyboardInterrupt
    with pytest.raises(typer.Exit) as out:  # in the CLI's context: reported, exit 130, cleared
        with errors.user_errors():
            checkpoint.pending_interrupt = KeyboardInterrupt  # (user_errors starts a clean run)
            checkpoint.raise_pending()
    assert out.value.exit_code == 130
    assert checkpoint.pending_interrupt is None
