"""Campaign (pipelines/campaign.py): joblib fan-out, determinism across worker counts, resume.

A tiny scene (23 filaments in a 3 um box, 0.1 s of assembly), 2 realizations, three pull directions
at two levels, so that one campaign takes seconds of compute.
"""
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from pipelines import checkpoint
from pipelines.assemble import assemble
from pipelines.campaign import campaign, run_dir
from pipelines.pull import pull

CFG = {"name": "tiny-campaign", "seed": 7, "box": [3.0, 3.0, 3.0],
       "filaments": {"count": 23, "length": 4.0, "elements": 4}, "linkers": {"count": 270},
       "assemble": {"time": 0.1, "dt": 0.01, "checkpoint_every": 5},
       "pull": {"levels": [1.0, 10.0], "directions": ["+t", "-t", "+n2"]},
       "campaign": {"realizations": 2}}
DIRS = CFG["pull"]["directions"]


def level_data(path):
    with h5py.File(path, "r") as f:
        return {k: f["levels"][k][()] for k in f["levels"] if k != "wall_time_s"}


def assert_same_pulls(a, b):
    for k, v in level_data(a).items():
        np.testing.assert_array_equal(level_data(b)[k], v, err_msg=f"{a.name}: {k}")


def positions(path):
    with h5py.File(path, "r") as f:
        return f["filaments/node_position"][()], f["filaments/node_quaternion"][()], f["crosslinks/element"][()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign") / "a"
    log = []
    campaign(CFG, out, jobs=2, progress=False, log=log)
    return out, log


def test_campaign_outputs_and_worker_threads(reference):
    out, log = reference
    for r in range(2):
        d = run_dir(out, r)
        assert checkpoint.is_complete(d / "assembled.h5", "assemble")
        assert checkpoint.is_complete(d / "equilibrated.h5", "equilibrate")
        for dr in DIRS:
            assert checkpoint.is_complete(d / f"pull_{dr}.h5", "pull")
    # one assemble and one equilibrate task per realization, one pull task per (realization, direction)
    assert sorted(t[0] for t in log) == sorted(["assemble"] * 2 + ["equilibrate"] * 2 + ["pull"] * 2 * len(DIRS))
    assert {t[3] for t in log} == {1}  # every worker ran with one numba thread
    # realizations differ (seeded per realization)
    assert not np.array_equal(positions(run_dir(out, 0) / "assembled.h5")[0],
                              positions(run_dir(out, 1) / "assembled.h5")[0])
    # the campaign recorded its config
    assert yaml.safe_load((out / "config.yaml").read_text())["name"] == "tiny-campaign"
    # and one log line per task, then one for the run
    import json
    lines = [json.loads(x) for x in (out / "campaign_log.jsonl").read_text().splitlines()]
    assert [x["kind"] for x in lines] == [t[0] for t in log] + ["run"]
    assert [x["task"] for x in lines[:-1]] == [t[1] for t in log]
    assert all(x["wall_s"] > 0 and x["jobs"] == 2 for x in lines)
    assert lines[-1]["tasks"] == len(log) and lines[-1]["wall_s"] >= max(x["wall_s"] for x in lines[:-1])


def test_alone_equals_inside_a_two_job_campaign(reference, tmp_path):
    """Realization 1 assembled and pulled here, in this process, gives the campaign's numbers."""
    out, _ = reference
    alone = tmp_path / "alone"
    assemble(CFG, alone, realization=1, progress=False)
    for a, b in zip(positions(alone / "assembled.h5"), positions(run_dir(out, 1) / "assembled.h5")):
        np.testing.assert_array_equal(a, b)
    shutil.rmtree(alone)
    alone.mkdir()
    shutil.copy(run_dir(out, 1) / "equilibrated.h5", alone / "equilibrated.h5")
    # a campaign's equilibrated.h5 records the config that determines it (no pull section): the pull
    # parameters come with the pull, as in the campaign's pull tasks
    for p in pull(alone, "all", {"pull": CFG["pull"]}, progress=False):
        assert_same_pulls(p, run_dir(out, 1) / p.name)


def test_killed_campaign_restarts_with_identical_results(reference, tmp_path):
    out, _ = reference
    b = tmp_path / "b"
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(CFG))
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "campaign", str(cfg_path), "-o", str(b), "-j", "2", "-q"],
                            cwd=os.path.dirname(os.path.dirname(__file__)), env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    target = run_dir(b, 0) / "assembling.h5"
    t0 = time.time()
    try:
        while not target.exists() and proc.poll() is None and time.time() - t0 < 300:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # kill the campaign and its workers mid-assembly
        proc.wait()
    assert target.exists(), "the campaign did not start assembling"
    assert not checkpoint.is_complete(run_dir(b, 0) / "assembled.h5", "assemble")
    assert (b / "campaign.lock").is_file()  # left by the killed campaign: it must not block the next
    # debris a killed writer could leave: a temp file, and a foreign/partial file under a final name
    (run_dir(b, 1)).mkdir(parents=True, exist_ok=True)
    (run_dir(b, 1) / "pull_+t.h5").write_bytes(b"not an HDF5 file")
    (run_dir(b, 1) / "equilibrated.h5.tmp").write_bytes(b"partial")
    with h5py.File(run_dir(b, 1) / "pull_-t.h5", "w") as f:  # HDF5 but never marked complete
        f.attrs["stage"] = "pull"
    campaign(CFG, b, jobs=2, progress=False)
    for r in range(2):
        for name in ("assembled.h5", "equilibrated.h5"):
            for x, y in zip(positions(run_dir(b, r) / name), positions(run_dir(out, r) / name)):
                np.testing.assert_array_equal(x, y)
        for d in DIRS:
            assert_same_pulls(run_dir(b, r) / f"pull_{d}.h5", run_dir(out, r) / f"pull_{d}.h5")


def test_folder_in_use_is_refused(tmp_path):
    """A live campaign's lock refuses a second campaign (exit 2, naming the holder); killed, it frees the folder."""
    d = tmp_path / "busy"
    d.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time\nfrom pipelines.campaign_lock import campaign_lock\n"
                               f"with campaign_lock({str(d)!r}):\n    print('locked', flush=True)\n    time.sleep(120)"],
                              cwd=os.path.dirname(os.path.dirname(__file__)), stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        cfg_path = tmp_path / "cfg.yaml"
        cfg_path.write_text(yaml.safe_dump(CFG))
        r = CliRunner().invoke(app, ["campaign", str(cfg_path), "-o", str(d), "-q"])
        assert r.exit_code == 2 and "in use by another netforce campaign" in r.output and f"pid {holder.pid}" in r.output
        assert sorted(p.name for p in d.iterdir()) == ["campaign.lock"]  # nothing else was written
    finally:
        holder.kill()
        holder.wait(timeout=30)
    assert "pid" in (d / "campaign.lock").read_text()  # the killed holder's record is still there
    from pipelines.campaign_lock import campaign_lock
    with campaign_lock(d):
        pass


def test_finished_campaign_is_skipped(reference):
    out, _ = reference
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*.h5")}
    log = []
    campaign(CFG, out, jobs=2, progress=False, log=log)
    assert log == []
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.h5")} == before


def test_bad_input_exit_2_names_the_key(reference, tmp_path):
    out, _ = reference
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**CFG, "campaign": {"realizations": 0}}))
    r = CliRunner().invoke(app, ["campaign", str(bad), "-o", str(tmp_path / "c"), "-q"])
    assert r.exit_code == 2 and "campaign.realizations" in r.output
    bad.write_text(yaml.safe_dump({**CFG, "pull": {"directions": ["+t", "up"]}}))
    r = CliRunner().invoke(app, ["campaign", str(bad), "-o", str(tmp_path / "c"), "-q"])
    assert r.exit_code == 2 and "pull.directions[1]" in r.output
    # resuming a directory with another scene is refused
    bad.write_text(yaml.safe_dump({**CFG, "seed": 8}))
    r = CliRunner().invoke(app, ["campaign", str(bad), "-o", str(out), "-q"])
    assert r.exit_code == 2 and "another config" in r.output
    r = CliRunner().invoke(app, ["campaign", "-o", str(tmp_path / "c"), "--jobs", "0", "-q"])
    assert r.exit_code == 2 and "jobs" in r.output
