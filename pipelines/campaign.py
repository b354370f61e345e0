"""``netforce campaign``: assemble, equilibrate and pull every realization of every sweep point.

Layout of a campaign without a ``sweep:`` block (``DIR``)::

    DIR/config.yaml              the scene config of the campaign (a resumed campaign must match it)
    DIR/campaign.lock            held while a campaign runs here (``pipelines.campaign_lock``)
    DIR/campaign_log.jsonl       one JSON line per finished task and per run
    DIR/r000/assembled.h5        stage 1 (and assembling.h5 while it runs)
    DIR/r000/equilibrated.h5     stage 2
    DIR/r000/pull_+t.h5 ...      stage 3, one file per direction
    DIR/r001/...

With a ``sweep:`` block (``pipelines.sweep``; ``docs/sweeps.md``) every stage output lives in a
stage folder named by its stage key (``pipelines.tasks``), shared by all points with that key, and
each point has a run folder of relative symbolic links to its stage files::

    DIR/config.yaml                                  the sweep config as last run
    DIR/sweep.json                                   the points: name, values, folder
    DIR/stages/assemble-<key>/r000/assembled.h5
    DIR/stages/equilibrate-<key>/r000/{equilibrated.h5, assembled.h5 -> ...}
    DIR/stages/pull-<key>/r000/{pull_+t.h5, ..., equilibrated.h5 -> ...}
    DIR/points/<name>/config.yaml                    the point's full resolved config
    DIR/points/<name>/r000/{assembled,equilibrated,pull_<dir>}.h5 -> ../../../stages/...

A point folder is a campaign folder of its own for ``netforce analyze``.  A sweep folder may be
rerun with a changed config: tasks whose keys are unchanged are kept, the others run.

The task graph and its execution are shared by the backends (``pipelines.tasks``,
``pipelines.campaign_run``): ``local`` (joblib's loky processes, ``jobs`` of them) or ``dask`` (a
``dask.distributed`` scheduler).  Each worker uses ``threads`` (default 1) numba/OpenMP/BLAS
threads, so J workers use J cores.  Results depend on neither: every random stream is keyed by
(seed, realization, stage, step) (``stage_rng``), and the equilibrate and pull stages are
deterministic.

Resume: a task is finished when its output file is a complete checkpoint
(``checkpoint.is_complete``: the ``complete`` attribute is written last, files are renamed into
place atomically); anything else (a missing file, a ``.tmp`` left by a killed writer, a truncated
or foreign file) is recomputed; a killed assembly resumes from ``assembling.h5``.

Log: every finished task appends one JSON line to ``DIR/campaign_log.jsonl`` (``kind``
``assemble``/``equilibrate``/``pull``/``failed``, ``task`` id, ``wall_s`` of the task, ``threads``,
``finished`` UTC time, ``jobs`` = workers, ``backend``), and every run of ``campaign`` one ``kind:
run`` line with its start, end and wall time: the wall time of a campaign spread over several runs
(a resumed one) is their sum.

Config section ``campaign: {realizations: 2, jobs: null}`` (``jobs`` null: all cores).  Without a
config the built-in ``QUICK_SCENE`` runs: the paper's filament and linker densities and protocol in
a 4 um box, 2 realizations.
"""
import datetime
import json
import os
import time as _time
from dataclasses import dataclass
from pathlib import Path

import yaml

from beamfem.static import ConvergenceError
from pipelines import checkpoint
from pipelines.campaign_lock import campaign_lock
from pipelines.config import ConfigError, loads_yaml
from pipelines.scene import merged, parse_scene
from pipelines.sweep import MANIFEST, expand, is_sweep
from pipelines.tasks import graph, is_done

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
LOG = "campaign_log.jsonl"


def run_dir(out, r):
    return Path(out) / f"r{r:03d}"


class CampaignError(ConvergenceError):
    """Some tasks failed to converge (the others finished; a rerun retries the failed ones)."""


@dataclass
class Plan:
    """What a campaign in ``out`` consists of: points, their run folders, tasks and links."""
    out: Path
    config: dict
    points: list                 # pipelines.sweep.Point
    folders: list                # run folder of each point
    realizations: int
    tasks: list                  # pipelines.tasks.Task, topological order
    links: list                  # (link, target) symbolic links of the sweep layout

    @property
    def sweep(self):
        return is_sweep(self.config)

    def pull_files(self):
        """Pull outputs as seen from the run folders."""
        return [f / f"r{r:03d}" / f"pull_{d}.h5" for p, f in zip(self.points, self.folders)
                for r in range(self.realizations) for d in p.config["pull"]["directions"]]


def plan(config=None, out="runs/campaign", realizations=None):
    """The campaign's ``Plan`` (nothing is written); ConfigError on any bad key or sweep path."""
    cfg = dict(QUICK_SCENE if config is None else config)
    points = expand(cfg)  # validates every point up front (ConfigError -> exit 2)
    base = parse_scene(points[0].config)
    n_real = base.campaign["realizations"] if realizations is None else realizations
    if n_real < 1:
        raise ConfigError(f"realizations must be >= 1, got {n_real}")
    out = Path(out).absolute()
    folders = [out / "points" / p.name for p in points] if is_sweep(cfg) else [out]
    tasks, links = graph(out, [(f, p.config) for f, p in zip(folders, points)], n_real,
                         "stages" if is_sweep(cfg) else "run")
    return Plan(out, cfg, points, folders, n_real, tasks, links)


def _yaml(cfg):
    return yaml.safe_dump(checkpoint._plain(cfg), sort_keys=False)


def _write(path, text):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _check_config(p):
    """Write DIR/config.yaml, or check that a resumed campaign fits the folder (a sweep may change)."""
    path = p.out / "config.yaml"
    if path.is_file():
        old = loads_yaml(path.read_text()) or {}
        if is_sweep(old) != p.sweep:
            kind = "a sweep" if is_sweep(old) else "a campaign without a sweep"
            raise ConfigError(f"campaign directory {str(p.out)!r} holds {kind} ({path}); use a new directory")
        if not p.sweep and _strip_campaign(old) != _strip_campaign(p.config):
            raise ConfigError(f"campaign directory {str(p.out)!r} holds a campaign with another config "
                              f"({path}); use a new directory")
        if not p.sweep:
            return
    _write(path, _yaml(p.config))


def _strip_campaign(cfg):
    d = checkpoint._plain(merged(cfg))
    d.pop("campaign", None)
    return yaml.safe_load(yaml.safe_dump(d, sort_keys=True))


def _link(link, target):
    """``link`` -> ``target`` as a relative symbolic link (replaced atomically if it differs)."""
    rel = os.path.relpath(target, link.parent)
    if link.is_symlink() and os.readlink(link) == rel:
        return
    link.parent.mkdir(parents=True, exist_ok=True)
    tmp = link.with_name(link.name + ".lnk")
    tmp.unlink(missing_ok=True)
    os.symlink(rel, tmp)
    os.replace(tmp, link)


def lay_out(p):
    """Create the folders, the links and the point configs of a plan.

    A link of a point's run folder that the plan does not make (a direction dropped, a file of
    another key) is removed: a run folder shows exactly its point's stage files."""
    for t in p.tasks:
        t.folder.mkdir(parents=True, exist_ok=True)
    for link, target in p.links:
        _link(link, target)
    planned = {link for link, _ in p.links}
    for folder in p.folders if p.sweep else []:
        for f in folder.glob("r[0-9][0-9][0-9]/*.h5"):
            if f.is_symlink() and f not in planned:
                f.unlink()
    if p.sweep:
        for pt, folder in zip(p.points, p.folders):
            _write(folder / "config.yaml", _yaml(pt.config))
        rows = [{"name": pt.name, "values": pt.values, "folder": str(f.relative_to(p.out))}
                for pt, f in zip(p.points, p.folders)]
        _write(p.out / MANIFEST, json.dumps(checkpoint._plain({"realizations": p.realizations, "points": rows}),
                                            indent=1))


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _log_line(out, record):
    with open(Path(out) / LOG, "a") as f:
        f.write(json.dumps(record) + "\n")


def _backend(backend, jobs, scheduler, threads, scene):
    """A function making the backend (its arguments checked now, before any work)."""
    from pipelines.campaign_run import DaskBackend, LocalBackend
    if threads < 1:
        raise ConfigError(f"threads must be >= 1, got {threads}")
    if backend == "dask":
        if scheduler is None:
            raise ConfigError("--backend dask needs --scheduler ADDRESS (e.g. tcp://host:8786) or a scheduler file")
        return lambda: DaskBackend(scheduler, threads)
    if backend != "local":
        raise ConfigError(f"backend must be local or dask, got {backend!r}")
    jobs = jobs if jobs is not None else (scene.campaign["jobs"] or os.cpu_count() or 1)
    if jobs < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs}")
    return lambda: LocalBackend(jobs, threads)


def with_protocol(config, protocol):
    """``config`` (None: ``QUICK_SCENE``) with its ``protocol`` key set (``netforce campaign
    --protocol``): the equilibration method and pull mode follow where the scene leaves them null."""
    return {**(QUICK_SCENE if config is None else config), "protocol": protocol}


def campaign(config=None, out="runs/campaign", realizations=None, jobs=None, progress=True, log=None,
             backend="local", scheduler=None, threads=1, timeout=None):
    """Run or resume a campaign (or sweep); returns the pull files as seen from the run folders.

    ``log`` (a list) receives one (kind, task id, wall seconds, numba threads[, error]) tuple per
    task run.  ``scheduler``: a Dask scheduler address or ``distributed.Client`` (backend dask).
    ``timeout``: seconds after which the run stops (ConfigError; rerun to resume).
    """
    from pipelines.campaign_run import execute
    p = plan(config, out, realizations)
    make_backend = _backend(backend, jobs, scheduler, threads, parse_scene(p.points[0].config))
    p.out.mkdir(parents=True, exist_ok=True)
    with campaign_lock(p.out):
        be = make_backend()
        workers = be.capacity()
        try:
            _check_config(p)
            lay_out(p)
            todo = [t for t in p.tasks if not is_done(t)]
            started, t_run = _now(), _time.perf_counter()

            def record(task, res):
                _ = log.append(res) if log is not None else None
                rec = {"kind": res[0], "task": res[1], "wall_s": round(res[2], 3), "threads": res[3],
                       "finished": _now(), "jobs": workers, "backend": be.name}
                _log_line(p.out, {**rec, **({"error": res[4]} if res[0] == "failed" else {})})

            try:
                failed = execute(p.tasks, be, record, progress, timeout)
            except BaseException:  # an interrupt: the workers' tasks must not run on unattended
                be.close(abort=True)
                raise
        finally:
            be.close()
        if todo:
            _log_line(p.out, {"kind": "run", "started": started, "finished": _now(), "jobs": workers,
                              "backend": be.name, "wall_s": round(_time.perf_counter() - t_run, 3),
                              "tasks": len(todo)})
    if failed:
        raise CampaignError(f"{len(failed)} task(s) failed (rerun the campaign to retry them): " + "; ".join(failed))
    return p.pull_files()


def describe(p):
    """Text lines of a plan: points, then tasks (``done``/``todo``, what each needs and writes)."""
    lines = [f"{len(p.points)} point(s) x {p.realizations} realization(s): {len(p.tasks)} tasks "
             f"({sum(is_done(t) for t in p.tasks)} done) in {p.out}"]
    for pt, folder in zip(p.points, p.folders):
        vals = ", ".join(f"{k} = {v}" for k, v in pt.values.items()) or "(no sweep)"
        lines.append(f"point {pt.name or '.'}: {vals} -> {folder.relative_to(p.out.parent)}")
    for kind in ("assemble", "equilibrate", "pull"):
        n = sum(t.kind == kind for t in p.tasks)
        lines.append(f"{kind}: {n} task(s) for {len(p.points) * p.realizations} point-realization(s)")
    for t in p.tasks:
        needs = f" needs {', '.join(t.needs)}" if t.needs else ""
        lines.append(f"  [{'done' if is_done(t) else 'todo'}] {t.id}{needs} -> {t.output.relative_to(p.out)}")
    return lines
