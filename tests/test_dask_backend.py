"""Campaigns on a Dask cluster (``--backend dask``): a ``LocalCluster`` of 2 worker processes on 127.0.0.1.

The same tiny scene as tests/test_campaign.py (23 filaments in a 3 um box), one realization, two
pull directions at two levels (the two pulls run side by side on the two workers).  "Identical files" means ``h5_compare.assert_same_content``: every
dataset and attribute equal, except the write time ``created`` and measured wall times.  Every
wait is bounded: the cluster's start, the campaign (``timeout``) and the killer thread.
"""
import json
import logging
import os
import signal
import threading
import time

import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from h5_compare import assert_same_content
from pipelines.campaign import campaign

distributed = pytest.importorskip("distributed")  # the `test` extra installs it

CFG = {"name": "tiny-dask", "seed": 5, "box": [3.0, 3.0, 3.0],
       "filaments": {"count": 23, "length": 4.0, "elements": 4}, "linkers": {"count": 270},
       "assemble": {"time": 0.2, "dt": 0.01, "checkpoint_every": 2},
       "pull": {"levels": [1.0, 10.0], "directions": ["+t", "+n2"]},
       "campaign": {"realizations": 1}}
TIMEOUT = 150  # s, one campaign on the cluster


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=logging.ERROR) as lc, \
            distributed.Client(lc, timeout=60) as client:
        client.wait_for_workers(2, timeout=60)
        yield lc, client


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "ref"
    campaign(CFG, out, jobs=2, progress=False)
    return out


def checkpoints(out):
    return sorted(str(p.relative_to(out)) for p in out.rglob("*.h5"))


def assert_identical(out, ref):
    assert checkpoints(out) == checkpoints(ref) and len(checkpoints(ref)) == 2 + 2
    for name in checkpoints(ref):
        assert_same_content(out / name, ref / name)


def _blas_threads():
    from threadpoolctl import threadpool_info
    return max([p["num_threads"] for p in threadpool_info()] or [1])


def test_dask_backend_writes_the_local_files(cluster, reference, tmp_path):
    """``netforce campaign CONFIG -o DIR --backend dask --scheduler ADDRESS``."""
    lc, client = cluster
    out = tmp_path / "dask"
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(CFG))
    r = CliRunner().invoke(app, ["campaign", str(cfg_path), "-o", str(out), "--backend", "dask",
                                 "--scheduler", lc.scheduler_address, "-q"])
    assert r.exit_code == 0, r.output
    assert "2 pull files" in r.output
    assert_identical(out, reference)
    lines = [json.loads(x) for x in (out / "campaign_log.jsonl").read_text().splitlines()]
    assert [x["kind"] for x in lines].count("run") == 1 and len(lines) == 4 + 1
    assert {x["backend"] for x in lines} == {"dask"} and {x["jobs"] for x in lines} == {2}
    # numba threads in each task (numba's count is per thread, so measured in the task)
    assert {x["threads"] for x in lines if x["kind"] != "run"} == {1}
    # one thread in every OpenMP/BLAS pool of each worker process (a process-wide limit)
    assert set(client.run(_blas_threads).values()) == {1}


def test_scheduler_file_and_bad_backend_arguments(cluster, tmp_path):
    from pipelines.campaign_run import DaskBackend
    lc, _ = cluster
    sched = tmp_path / "scheduler.json"  # as `dask scheduler --scheduler-file` writes it
    sched.write_text(json.dumps({"type": "Scheduler", "address": lc.scheduler_address}))
    backend = DaskBackend(str(sched))
    try:
        assert backend.capacity() == 2
    finally:
        backend.close()
    for args, message in ((["--backend", "dask"], "--backend dask needs --scheduler"),
                          (["--backend", "mpi"], "backend must be local or dask, got 'mpi'"),
                          (["--threads", "0"], "threads must be >= 1")):
        r = CliRunner().invoke(app, ["campaign", "-o", str(tmp_path / "never"), "-q", *args])
        assert r.exit_code == 2 and message in r.output
    assert not (tmp_path / "never").exists()


def test_worker_killed_mid_task_still_gives_the_same_campaign(cluster, reference, tmp_path):
    lc, client = cluster
    out = tmp_path / "killed"
    pids = client.run(os.getpid)
    killed = {}

    def kill_one_mid_assembly():
        t_end = time.monotonic() + TIMEOUT
        while time.monotonic() < t_end:
            for worker, keys in client.processing().items():
                for key in map(str, keys):
                    if not key.startswith("assemble-"):
                        continue
                    run = out / f"r{key.split('/r')[1][:3]}"
                    if (run / "assembling.h5").exists() and not (run / "assembled.h5").exists():
                        os.kill(pids[worker], signal.SIGKILL)
                        killed.update(worker=worker, task=key, run=run.name)
                        return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_one_mid_assembly, daemon=True)
    killer.start()
    log = []
    campaign(CFG, out, backend="dask", scheduler=client, progress=False, log=log, timeout=TIMEOUT)
    killer.join(timeout=10)
    assert killed, "no worker was killed in the middle of an assembly"
    # the killed task ran again to completion (on a live worker) and everything matches
    assert [t[0] for t in log].count("assemble") == 1 and len(log) == 4
    assert_identical(out, reference)
