"""The static equilibration's resume point: ``Mechanics.relax(start=...)`` continued from any
``RelaxState`` that ``on_resume_point`` reported follows the same attempts as the uninterrupted
relaxation (final state bitwise equal, same statistics), and ``equilibrate`` stopped after a
partial write of ``equilibrating.h5`` and run again writes the uninterrupted run's file.

The network is ``tests/test_pull.build_network``'s (16 filaments, far from equilibrium);
``step_max_iter: 2`` makes the relaxation halve steps 6 times, so that resume points with failed
attempts (``fails``) and held step sizes (``hold``) are among those resumed.
"""
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pipelines import checkpoint
from pipelines import equilibrate as eq
from pipelines.equilibrate import equilibrate, load_network
from pipelines.mechanics import Mechanics
from tests.h5_compare import assert_same_content
from tests.test_pull import build_network

ROOT = Path(__file__).resolve().parents[1]
TOL, STEP_ITER = 1e-8, 2
# the pseudo-time relaxation from dt itself (start_halvings 0), so that its first steps fail and the
# resume points hold halved and held steps
SECTION = {"numerics": {"equilibrate": {"step_max_iter": STEP_ITER, "start_halvings": 0}}}


@pytest.fixture(scope="module")
def assembled(tmp_path_factory):
    d = tmp_path_factory.mktemp("relax_resume")
    build_network(d / "assembled.h5")
    return d / "assembled.h5"


def relaxation(path):
    net, _, _ = load_network(path, "assemble")
    return net.model, Mechanics(net)


def relax(mech, **kw):
    return mech.relax(1.0, TOL, step_max_iter=STEP_ITER, **kw)


def test_relax_continued_from_its_resume_points_equals_uninterrupted(assembled):
    model, mech = relaxation(assembled)
    points = []
    stats = relax(mech, on_resume_point=lambda s: points.append((s, [a.copy() for a in model.state()])))
    final = [a.copy() for a in model.state()]
    assert stats["halvings"] > 0 and any(s.fails for s, _ in points) and any(s.hold for s, _ in points)
    chosen = [points[0]] + [p for p in points if p[0].fails][:1] + [p for p in points if p[0].hold == 2][:1] + [points[-1]]
    for state, at in chosen:
        model2, mech2 = relaxation(assembled)
        model2.set_state(at)
        assert relax(mech2, start=state) == stats, state
        for a, b in zip(final, model2.state()):
            assert np.array_equal(a, b, equal_nan=True), state
    # the test sees a lost field: the same point with its hold dropped takes other steps
    state, at = next(p for p in points if p[0].hold == 2)
    model3, mech3 = relaxation(assembled)
    model3.set_state(at)
    assert relax(mech3, start=dataclasses.replace(state, hold=0))["pseudo_time"] != stats["pseudo_time"]


class Stop(Exception):
    pass


def run_dir(tmp_path, name, assembled):
    d = tmp_path / name
    d.mkdir()
    shutil.copy(assembled, d / "assembled.h5")
    return d


@pytest.mark.parametrize("writes", [3, 10])  # resume points with hold = 2
def test_equilibrate_stopped_after_a_partial_write_resumes_to_the_same_file(tmp_path, assembled, monkeypatch, writes):
    monkeypatch.setenv(checkpoint.INTERVAL_ENV, "0")
    ref = run_dir(tmp_path, "ref", assembled)
    equilibrate(ref, SECTION, progress=False)
    d = run_dir(tmp_path, "stopped", assembled)
    save, done = eq.PartialCheckpoint.save, []

    def stopping(self, attrs, final=False):
        save(self, attrs, final)
        done.append(attrs["steps"])
        if len(done) == writes:
            raise Stop()
    monkeypatch.setattr(eq.PartialCheckpoint, "save", stopping)
    with pytest.raises(Stop):
        equilibrate(d, SECTION, progress=False)
    attrs, _ = checkpoint.read(d / eq.PARTIAL, eq.PARTIAL_STAGE)
    assert attrs["steps"] == done[-1] and attrs["relax_hold"] > 0
    monkeypatch.setattr(eq.PartialCheckpoint, "save", save)
    monkeypatch.setattr(checkpoint, "resumed_from", None)
    equilibrate(d, SECTION, progress=False)
    assert checkpoint.resumed_from == (d / eq.PARTIAL, eq.PARTIAL_STAGE)  # for the interrupt message
    assert sorted(p.name for p in d.iterdir()) == ["assembled.h5", "equilibrated.h5"]
    assert_same_content(ref / eq.OUTPUT, d / eq.OUTPUT)


def test_a_partial_of_another_equilibrate_section_is_ignored(tmp_path, assembled, monkeypatch, capsys):
    monkeypatch.setenv(checkpoint.INTERVAL_ENV, "0")
    ref = run_dir(tmp_path, "ref", assembled)
    equilibrate(ref, progress=False)
    d = run_dir(tmp_path, "other", assembled)
    save = eq.PartialCheckpoint.save

    def stopping(self, attrs, final=False):
        save(self, attrs, final)
        raise Stop()
    monkeypatch.setattr(eq.PartialCheckpoint, "save", stopping)
    with pytest.raises(Stop):
        equilibrate(d, SECTION, progress=False)  # another step_max_iter
    monkeypatch.setattr(eq.PartialCheckpoint, "save", save)
    equilibrate(d, progress=True)
    assert "not resuming from equilibrating.h5: it belongs to another start" in capsys.readouterr().err
    assert_same_content(ref / eq.OUTPUT, d / eq.OUTPUT)


@pytest.mark.parametrize("sig, code, name", [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
def test_signal_during_the_static_equilibration_names_the_partial(tmp_path, assembled, capsys, sig, code, name):
    """``netforce equilibrate`` signalled once it has written a partial: one line naming it, and
    the rerun resumes from it (``resuming equilibrating.h5``) to the uninterrupted run's file."""
    cfg = tmp_path / "section.yaml"
    cfg.write_text(json.dumps(SECTION) + "\n")  # (JSON is YAML)
    ref, d = run_dir(tmp_path, "ref", assembled), run_dir(tmp_path, "signalled", assembled)
    equilibrate(ref, SECTION, progress=False)
    env = dict(os.environ, **{checkpoint.INTERVAL_ENV: "0", checkpoint.DELAY_ENV: "0.3"})
    cmd = [sys.executable, "-m", "cli.main", "equilibrate", str(d), "-c", str(cfg), "-q"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    partial = d / eq.PARTIAL
    while not partial.exists() and proc.poll() is None:
        time.sleep(0.002)
    time.sleep(0.05)  # the next write (held open 0.3 s) is under way: the signal lands inside it
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"interrupted ({name}): last checkpoint written: {partial} (equilibrate-partial)")
    assert "run the same command again to resume" in lines[0]
    assert not (d / (eq.PARTIAL + ".tmp")).exists()
    equilibrate(d, SECTION, progress=True)
    assert "resuming equilibrating.h5" in capsys.readouterr().err
    assert_same_content(ref / eq.OUTPUT, d / eq.OUTPUT)
    assert not partial.exists()
