"""``netforce campaign``: assemble, equilibrate and pull every realization, fanned out with joblib.

Layout of ``DIR``::

    DIR/config.yaml              the scene config of the campaign (a resumed campaign must match it)
    DIR/r000/assembled.h5        stage 1 (and assembling.h5 while it runs)
    DIR/r000/equilibrated.h5     stage 2
    DIR/r000/pull_+t.h5 ...      stage 3, one file per direction
    DIR/r001/...

Work is done in two waves of independent tasks: (1) assemble + equilibrate of every realization,
(2) every (realization, direction) pull.  joblib's process-based ``loky`` backend runs them on
``jobs`` workers; each worker is limited to one numba/OpenMP/MKL/OpenBLAS thread
(``inner_max_num_threads=1``, which sets ``NUMBA_NUM_THREADS``, ``OMP_NUM_THREADS``,
``MKL_NUM_THREADS``, ... in the workers) so that J workers use J cores.  Results do not depend on
``jobs``: every random stream is keyed by (seed, realization, stage, step) (``stage_rng``), and the
equilibrate and pull stages are deterministic.

Resume: a stage is finished when its output file is a complete checkpoint
(``checkpoint.is_complete``: the ``complete`` attribute is written last, files are renamed into
place atomically); anything else (a missing file, a ``.tmp`` left by a killed writer, a truncated
or foreign file) is recomputed; a killed assembly resumes from ``assembling.h5``.

Log: every finished task appends one JSON line to ``DIR/campaign_log.jsonl`` (``kind``
``prepare``/``pull``/``failed``, ``task``, ``wall_s`` of the task, ``threads``, ``finished`` UTC
time, ``jobs``), and every run of ``campaign`` one ``kind: run`` line with its start, end and wall
time: the wall time of a campaign spread over several runs (a resumed one) is their sum.

Config section ``campaign: {realizations: 2, jobs: null}`` (``jobs`` null: all cores).  Without a
config the built-in ``QUICK_SCENE`` runs: the paper's filament and linker densities and protocol in
a 4 um box, 2 realizations.
"""
import datetime
import json
import os
import sys
import time as _time
from pathlib import Path

import yaml

from beamfem import runtime
from beamfem.dynamics import StepError
from beamfem.static import ConvergenceError
from pipelines import checkpoint
from pipelines.config import ConfigError, loads_yaml
from pipelines.scene import merged, parse_scene

# The paper's densities (834 filaments and 1e4 linkers per 1000 um^3) in a 4 um periodic cube:
# 64/1000 * 834 = 53 filaments of 4 um, 640 linkers, 1.5 s of assembly, 1 s-equivalent static
# equilibration, six static pulls to 100 pN; 2 realizations.
QUICK_SCENE = {
    "name": "quick",
    "seed": 11,
    "box": [4.0, 4.0, 4.0],
    "filaments": {"count": 53, "length": 4.0, "elements": 4},
    "linkers": {"count": 640, "free_binding": "sphere"},  # as configs/paper.yaml
    "assemble": {"time": 1.5, "dt": 0.01, "checkpoint_every": 10},
    "campaign": {"realizations": 2},
}

# relative costs for the ETA (measured on the quick scene: wall seconds per unit)
WEIGHT_ASSEMBLE_STEP = 1.0
WEIGHT_EQUILIBRATE = 10.0
WEIGHT_PULL_LEVEL = 1.0


def run_dir(out, r):
    return Path(out) / f"r{r:03d}"


def _threads():
    """numba threads of this process (1 in a campaign worker: joblib sets NUMBA_NUM_THREADS=1)."""
    import numba
    return numba.get_num_threads()


class CampaignError(ConvergenceError):
    """Some tasks failed to converge (the others finished; a rerun retries the failed ones)."""


def task_prepare(cfg, out, r):
    """Assemble and equilibrate realization r (each skipped when complete)."""
    runtime.configure()  # the worker's thread runtimes and allocator (docs/runtime.md)
    from pipelines.assemble import assemble
    from pipelines.equilibrate import equilibrate
    t0 = _time.perf_counter()
    d = run_dir(out, r)
    try:
        assemble(cfg, d, realization=r, progress=False)
        equilibrate(d, progress=False)
    except (ConvergenceError, StepError) as err:
        return ("failed", r, _time.perf_counter() - t0, _threads(), f"r{r:03d}: {err}")
    return ("prepare", r, _time.perf_counter() - t0, _threads())


def task_pull(out, r, direction):
    runtime.configure()
    from pipelines.pull import pull
    t0 = _time.perf_counter()
    try:
        pull(run_dir(out, r), [direction], progress=False)
    except ConvergenceError as err:
        return ("failed", (r, direction), _time.perf_counter() - t0, _threads(), str(err))
    return ("pull", (r, direction), _time.perf_counter() - t0, _threads())


class CampaignProgress:
    """One line on stderr: tasks done, weighted fraction, elapsed and ETA."""

    def __init__(self, total_weight, n_tasks, enabled=True):
        self.total, self.n, self.enabled = total_weight, n_tasks, enabled
        self.done_w, self.done_n = 0.0, 0
        self.t0 = _time.perf_counter()
        self.show("starting")

    def advance(self, weight, what):
        self.done_w += weight
        self.done_n += 1
        self.show(what)

    def show(self, what):
        if not self.enabled:
            return
        el = _time.perf_counter() - self.t0
        frac = self.done_w / self.total if self.total else 1.0
        eta = el * (1 - frac) / frac if frac > 0 else float("nan")
        eta_s = f"{eta:.0f}s" if eta == eta else "?"
        print(f"\rcampaign {self.done_n}/{self.n} tasks {100 * frac:5.1f}% wall {el:.0f}s eta {eta_s} [{what}]   ",
              end="", file=sys.stderr, flush=True)

    def close(self):
        if self.enabled:
            print(file=sys.stderr)


def _check_config(out, cfg):
    """Write DIR/config.yaml, or check that a resumed campaign uses the same scene."""
    path = Path(out) / "config.yaml"
    text = yaml.safe_dump(checkpoint._plain(merged(cfg)), sort_keys=True)
    if path.is_file():
        old = yaml.safe_dump(checkpoint._plain(merged(loads_yaml(path.read_text()) or {})), sort_keys=True)
        if _strip_campaign(old) != _strip_campaign(text):
            raise ConfigError(f"campaign directory {str(out)!r} holds a campaign with another config "
                              f"({path}); use a new directory")
    else:
        tmp = path.with_name("config.yaml.tmp")
        tmp.write_text(yaml.safe_dump(checkpoint._plain(cfg), sort_keys=False))
        os.replace(tmp, path)


def _strip_campaign(text):
    d = yaml.safe_load(text)
    d.pop("campaign", None)
    return d


LOG = "campaign_log.jsonl"


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _log_line(out, record):
    with open(Path(out) / LOG, "a") as f:
        f.write(json.dumps(record) + "\n")


def _task_record(res, jobs):
    rec = {"kind": res[0], "task": list(res[1]) if isinstance(res[1], tuple) else res[1], "wall_s": round(res[2], 3),
           "threads": res[3], "finished": _now(), "jobs": jobs}
    if res[0] == "failed":
        rec["error"] = res[4]
    return rec


def campaign(config=None, out="runs/campaign", realizations=None, jobs=None, progress=True, log=None):
    """Run or resume a campaign; returns {realization: [paths]} of the pull outputs.

    ``log`` (a list) receives one (kind, task, wall seconds, numba threads) tuple per task run.
    """
    from joblib import Parallel, delayed, parallel_config

    from pipelines.pull import output_name
    cfg = dict(QUICK_SCENE if config is None else config)
    scene = parse_scene(cfg)  # validates everything up front (ConfigError -> exit 2)
    n_real = scene.campaign["realizations"] if realizations is None else realizations
    if n_real < 1:
        raise ConfigError(f"realizations must be >= 1, got {n_real}")
    jobs = jobs if jobs is not None else (scene.campaign["jobs"] or os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_config(out, cfg)
    dirs = scene.pull["directions"]
    steps = int(round(scene.assemble["time"] / scene.assemble["dt"]))
    w_prep = WEIGHT_ASSEMBLE_STEP * steps * max(scene.n_filaments, 1) / 53 + WEIGHT_EQUILIBRATE
    w_pull = WEIGHT_PULL_LEVEL * len(scene.pull["levels"]) * max(scene.n_filaments, 1) / 53
    prep = [r for r in range(n_real)
            if not checkpoint.is_complete(run_dir(out, r) / "equilibrated.h5", "equilibrate")]
    pulls = [(r, d) for r in range(n_real) for d in dirs
             if not checkpoint.is_complete(run_dir(out, r) / output_name(d), "pull")]
    bar = CampaignProgress(w_prep * len(prep) + w_pull * len(pulls), len(prep) + len(pulls), progress)
    failed = []
    started, t_run = _now(), _time.perf_counter()
    with parallel_config(backend="loky", inner_max_num_threads=1):
        par = Parallel(n_jobs=jobs, return_as="generator_unordered")
        if prep:
            for res in par(delayed(task_prepare)(cfg, out, r) for r in prep):
                _ = log.append(res) if log is not None else None
                _log_line(out, _task_record(res, jobs))
                failed += [res[4]] if res[0] == "failed" else []
                bar.advance(w_prep, f"r{res[1]:03d} {'FAILED' if res[0] == 'failed' else 'assembled+equilibrated'}")
        ready = {r for r in range(n_real) if checkpoint.is_complete(run_dir(out, r) / "equilibrated.h5", "equilibrate")}
        pulls = [(r, d) for r, d in pulls if r in ready]
        if pulls:
            for res in par(delayed(task_pull)(out, r, d) for r, d in pulls):
                _ = log.append(res) if log is not None else None
                _log_line(out, _task_record(res, jobs))
                failed += [res[4]] if res[0] == "failed" else []
                bar.advance(w_pull, f"r{res[1][0]:03d} pull {res[1][1]}{' FAILED' if res[0] == 'failed' else ''}")
    bar.close()
    if prep or pulls:
        _log_line(out, {"kind": "run", "started": started, "finished": _now(), "jobs": jobs,
                        "wall_s": round(_time.perf_counter() - t_run, 3), "tasks": len(prep) + len(pulls)})
    if failed:
        raise CampaignError(f"{len(failed)} task(s) failed (rerun the campaign to retry them): " + "; ".join(failed))
    return {r: [run_dir(out, r) / output_name(d) for d in dirs] for r in range(n_real)}
