"""Kill anywhere, lose nothing: SIGKILL a run at chosen moments, restart it each time, and compare
the finished files with those of an uninterrupted run.

Two runs (subprocesses): the three stages (assemble, equilibrate with the damped method, one
static pull) killed at 11 moments spread over the stages, and assemble + the static
equilibration (the default method; ``step_max_iter: 2`` makes it halve steps, so that the
partials hold failed attempts and held step sizes) killed at 4 moments inside the equilibration.
Both equilibration methods checkpoint their pseudo-time steps.  The kills land
inside checkpoint writes (``NETFORCE_CHECKPOINT_WRITE_DELAY`` holds every write open between its
first and second group, so that ``NAME.tmp`` is half written when the kill comes), between them
(while a step or a load level is being computed).  After every
kill the same command is started again; it resumes from the last partial checkpoint.  The
finished ``assembled.h5``, ``equilibrated.h5`` and ``pull_+t.h5`` must equal the uninterrupted
run's dataset for dataset (bitwise; ``levels/wall_time_s`` aside) and in their root attributes
(provenance and wall times aside), and no ``.tmp`` or partial file may be left.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
# the damped equilibration: 7 steps, resume points after steps 3 and 6 (checkpoint_every), where
# the step after factors afresh; a partial written after any other step would resume on a step that
# the uninterrupted run started on its last step's factors, and differ from it
SCENE = {"name": "kill-test", "seed": 7, "box": [3.0, 3.0, 3.0],
         "filaments": {"count": 23, "length": 4.0, "elements": 4},
         "linkers": {"count": 270, "free_binding": "sphere"},
         "assemble": {"time": 0.2, "dt": 0.01, "checkpoint_every": 2},
         "equilibrate": {"method": "damped", "time": 0.07, "dt": 0.01, "checkpoint_every": 3},
         "pull": {"levels": [1.0, 2.0, 4.0, 8.0], "directions": ["+t"]}}
STATIC_SCENE = {**SCENE, "assemble": {**SCENE["assemble"], "checkpoint_every": 20},
                "equilibrate": {"method": "static"}, "numerics": {"equilibrate": {"step_max_iter": 2}}}
DRIVER = ("import sys\n"
          "from pipelines.assemble import assemble\n"
          "from pipelines.config import load_yaml\n"
          "from pipelines.equilibrate import equilibrate\n"
          "from pipelines.pull import pull\n"
          "assemble(load_yaml(sys.argv[1]), sys.argv[2], progress=False)\n"
          "equilibrate(sys.argv[2], progress=False)\n"
          "if sys.argv[3] == 'pull':\n"
          "    pull(sys.argv[2], 'all', progress=False)\n")
FILES = ("assembled.h5", "equilibrated.h5", "pull_+t.h5")
STATIC_FILES = FILES[:2]
VOLATILE_ATTRS = {"created", "git_commit", "netforce_version", "wall_time_s", "wall_time_total_s", "cpu_time_s",
                  "cpu_time_total_s"}
WRITE_DELAY = 0.15  # s: every checkpoint write stays open this long

# (file whose NAME.tmp is watched, which appearance of it after the start, when to kill):
# "write" kills while NAME.tmp is open; "after" 0.03 s after the rename (computing the next
# step / level); ("start", seconds) kills at a fixed time after the start (not used in KILLS: how
# far a run gets in a fixed time depends on the machine's load, and a kill after the stage it was
# meant for misses the next kill point)
KILLS = [("assembling.h5", 1, "write"), ("assembling.h5", 2, "after"), ("assembling.h5", 1, "write"),
         ("assembling.h5", 3, "after"), ("assembled.h5", 1, "write"), ("equilibrating.h5", 1, "write"),
         ("equilibrating.h5", 2, "after"), ("equilibrated.h5", 1, "write"), ("pull_+t.partial.h5", 1, "write"),
         ("pull_+t.partial.h5", 2, "after"), ("pull_+t.h5", 1, "write")]
# the static equilibration writes a partial after every attempt (NETFORCE_CHECKPOINT_INTERVAL_S=0):
# each restart resumes one to three attempts back
STATIC_KILLS = [("equilibrating.h5", 1, "write"), ("equilibrating.h5", 2, "after"), ("equilibrating.h5", 3, "write"),
                ("equilibrated.h5", 1, "write")]


def start(cfg, d, delay, last):
    env = dict(os.environ, NETFORCE_CHECKPOINT_INTERVAL_S="0", NETFORCE_CHECKPOINT_WRITE_DELAY=str(delay))
    return subprocess.Popen([sys.executable, "-c", DRIVER, str(cfg), str(d), last], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)


def wait_and_kill(proc, d, name, nth, when, timeout=60.0):
    """SIGKILL ``proc`` at the moment described by (name, nth, when); True if it was still running."""
    t0 = time.monotonic()
    if name == "start":
        while proc.poll() is None and time.monotonic() - t0 < nth:
            time.sleep(0.005)
    else:
        tmp, seen, present = d / (name + ".tmp"), 0, False
        while proc.poll() is None and time.monotonic() - t0 < timeout:
            now = tmp.exists()
            if now and not present:
                seen += 1
                if seen == nth and when == "write":
                    break
            if present and not now and seen == nth:  # renamed into place
                time.sleep(0.03)
                break
            present = now
            time.sleep(0.002)
    alive = proc.poll() is None
    if alive:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return alive


def contents(path):
    with h5py.File(path, "r") as f:
        data = {}
        f.visititems(lambda k, v: data.__setitem__(k, v[()]) if isinstance(v, h5py.Dataset) else None)
        attrs = {k: v for k, v in f.attrs.items() if k not in VOLATILE_ATTRS}
    data.pop("levels/wall_time_s", None)
    return data, attrs


def kill_and_resume(tmp_path, scene, last, kills, files):
    """Run ``scene`` to stage ``last`` uninterrupted and, beside it, killed at each of ``kills`` and
    restarted; the finished ``files`` must be equal."""
    cfg = tmp_path / "scene.yaml"
    cfg.write_text(yaml.safe_dump(scene))
    ref_dir, run_dir = tmp_path / "reference", tmp_path / "killed"
    reference = start(cfg, ref_dir, 0, last)  # runs beside the killed ones
    killed_at = []
    for name, nth, when in kills:
        proc = start(cfg, run_dir, WRITE_DELAY, last)
        if wait_and_kill(proc, run_dir, name, nth, when):
            killed_at.append((name, nth, when))
    final = start(cfg, run_dir, 0, last)
    assert final.wait() == 0, final.stderr.read().decode()
    assert reference.wait() == 0, reference.stderr.read().decode()
    assert len(killed_at) == len(kills), f"only {killed_at} hit a running process"
    assert sorted(p.name for p in run_dir.iterdir()) == sorted(files)  # no .tmp, no partial left
    for f in files:
        (a, aa), (b, ba) = contents(ref_dir / f), contents(run_dir / f)
        assert a.keys() == b.keys(), f
        for k in a:
            assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), f"{f}: {k}"
        assert aa.keys() == ba.keys(), f
        for k in aa:
            assert np.array_equal(aa[k], ba[k]), f"{f}: attribute {k}: {aa[k]!r} != {ba[k]!r}"
    return contents(ref_dir / files[-1])[1]


def test_sigkill_at_eleven_moments_then_resume_equals_uninterrupted(tmp_path):
    kill_and_resume(tmp_path, SCENE, "pull", KILLS, FILES)


def test_sigkill_inside_the_static_equilibration_then_resume_equals_uninterrupted(tmp_path):
    attrs = kill_and_resume(tmp_path, STATIC_SCENE, "equilibrate", STATIC_KILLS, STATIC_FILES)
    assert attrs["method"] == "static" and attrs["halvings"] > 0 and attrs["converged"]
