"""The campaign's task graph: which task writes which file from which, in one place for every backend.

Three kinds of task per (point, realization): ``assemble`` -> ``assembled.h5``, ``equilibrate``
(needs the assembly) -> ``equilibrated.h5``, and one ``pull`` per direction (needs the
equilibration) -> ``pull_<direction>.h5``.  Each task runs a stage function in its stage folder
(``pipelines.assemble.assemble``, ``pipelines.equilibrate.equilibrate``, ``pipelines.pull.pull``)
and is idempotent (a complete output is kept) and atomic (checkpoints are renamed into place
complete), so a task can be run again at any time, e.g. after its worker was lost.

Stage keys: a stage's output is determined by the config its stage function receives, and by its
input file.  ``key(kind)`` is the first 12 hex digits of the SHA-256 of that config part (canonical
JSON, numbers as floats) together with the upstream key:

* assembly: the resolved config without ``equilibrate``, ``pull`` and ``campaign``;
* equilibration: the assembly key and the ``equilibrate`` section;
* pull: the equilibration key and the ``pull`` section without ``directions`` (each pull task
  gets ``directions: [its direction]``, so the file it writes does not depend on the others).

Points whose keys agree share the task (and its file); the realization index is the folder
``rNNN`` below the stage folder.  Folders: ``stage_dir(out, kind, key, r)`` in a sweep
(``DIR/stages/<kind>-<key>/rNNN``), or one run folder ``DIR/rNNN`` for all stages of a campaign
without a sweep (``layout="run"``).
"""
import hashlib
import json
import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

from pipelines.scene import protocol_levels

KINDS = ("assemble", "equilibrate", "pull")
OUTPUT = {"assemble": "assembled.h5", "equilibrate": "equilibrated.h5"}
# sections a stage's key leaves out: the later stages' and the campaign's (no effect on results);
# ``protocol`` acts only through the resolved equilibrate.method and pull.mode, so the two
# protocols of a scene share its assembly
LATER = {"assemble": ("equilibrate", "pull", "campaign", "protocol"), "equilibrate": ("pull", "campaign"),
         "pull": ("campaign",)}
# relative costs for the ETA (wall seconds per unit on the quick scene, 53 filaments)
WEIGHT_ASSEMBLE_STEP = 1.0
WEIGHT_EQUILIBRATE = 10.0
WEIGHT_PULL_LEVEL = 1.0


@dataclass(frozen=True)
class Task:
    """One unit of work: run stage ``kind`` in ``folder``, writing ``output``, after ``needs``."""
    id: str
    kind: str
    folder: Path
    output: Path
    needs: tuple
    config: dict = field(hash=False, compare=False)
    realization: int = 0
    direction: str = None
    weight: float = 1.0


def output_name(kind, direction=None):
    return f"pull_{direction}.h5" if kind == "pull" else OUTPUT[kind]


def _canon(x):
    if isinstance(x, dict):
        return {str(k): _canon(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canon(v) for v in x]
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x)
    return x


def digest(obj):
    """12 hex digits of the SHA-256 of ``obj`` as canonical JSON."""
    text = json.dumps(_canon(obj), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def stage_configs(cfg):
    """{kind: what its stage function receives}: the assembly config, then the stage overrides."""
    pull = {k: v for k, v in cfg["pull"].items() if k != "directions"}
    return {"assemble": {k: v for k, v in cfg.items() if k not in LATER["assemble"]},
            "equilibrate": {"equilibrate": cfg["equilibrate"]},
            "pull": {"pull": pull}}


def stage_keys(cfg):
    """{kind: key} of a resolved point config (each key includes the upstream one)."""
    keys, up = {}, None
    for kind, part in stage_configs(cfg).items():
        keys[kind] = up = digest({"after": up, kind: part})
    return keys


def stage_dir(out, kind, key, r):
    return Path(out) / "stages" / f"{kind}-{key}" / f"r{r:03d}"


def weights(cfg):
    """ETA weights {kind: weight} of one task (cost grows with the filament count)."""
    size = max(cfg["filaments"]["count"], 1) / 53
    steps = int(round(cfg["assemble"]["time"] / cfg["assemble"]["dt"]))
    p = cfg["pull"]
    n_levels = len(p["levels"] if p["levels"] is not None else protocol_levels(p))
    return {"assemble": WEIGHT_ASSEMBLE_STEP * steps * size, "equilibrate": WEIGHT_EQUILIBRATE * size,
            "pull": WEIGHT_PULL_LEVEL * n_levels * size}


def point_tasks(out, point_cfg, r, run_folder, layout):
    """(tasks, links) of one point's realization r.

    ``links``: [(link path, target path)] -- in the sweep layout, each stage folder's input and each
    of the point's run-folder files is a relative symbolic link to the stage file it stands for.
    """
    keys, parts, w = stage_keys(point_cfg), stage_configs(point_cfg), weights(point_cfg)
    folder = {k: (run_folder if layout == "run" else stage_dir(out, k, keys[k], r)) for k in KINDS}
    ids = {k: f"{k}-{keys[k]}/r{r:03d}" for k in KINDS}
    tasks = [Task(ids["assemble"], "assemble", folder["assemble"], folder["assemble"] / OUTPUT["assemble"], (),
                  parts["assemble"], r, None, w["assemble"]),
             Task(ids["equilibrate"], "equilibrate", folder["equilibrate"],
                  folder["equilibrate"] / OUTPUT["equilibrate"], (ids["assemble"],), parts["equilibrate"], r, None,
                  w["equilibrate"])]
    for d in point_cfg["pull"]["directions"]:
        cfg = {"pull": {**parts["pull"]["pull"], "directions": [d]}}
        tasks.append(Task(f"{ids['pull']}/{d}", "pull", folder["pull"], folder["pull"] / output_name("pull", d),
                          (ids["equilibrate"],), cfg, r, d, w["pull"]))
    links = []
    if layout != "run":
        links += [(folder["equilibrate"] / OUTPUT["assemble"], folder["assemble"] / OUTPUT["assemble"]),
                  (folder["pull"] / OUTPUT["equilibrate"], folder["equilibrate"] / OUTPUT["equilibrate"])]
        links += [(run_folder / t.output.name, t.output) for t in tasks]
    return tasks, links


def graph(out, points, realizations, layout):
    """(tasks in a topological order, deduplicated by id; links) of every point and realization.

    ``points``: [(run folder, resolved config)].
    """
    by_id, links = {}, []
    for r in range(realizations):
        for folder, cfg in points:
            ts, ls = point_tasks(out, cfg, r, Path(folder) / f"r{r:03d}", layout)
            for t in ts:
                by_id.setdefault(t.id, t)
            links += ls
    order = {k: i for i, k in enumerate(KINDS)}
    return sorted(by_id.values(), key=lambda t: (order[t.kind], t.realization)), links


def is_done(task):
    from pipelines import checkpoint
    return checkpoint.is_complete(task.output, task.kind)


def limit_threads(threads):
    """numba, OpenMP and BLAS (MKL, OpenBLAS) threads of this process; returns the numba count."""
    import numba
    from threadpoolctl import threadpool_limits
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    threadpool_limits(limits=threads)
    return numba.get_num_threads()


def run_task(task, threads=1):
    """Run ``task`` here (kept if complete); (kind or "failed", id, wall s, numba threads[, error])."""
    from beamfem.dynamics import StepError
    from beamfem.static import ConvergenceError
    from pipelines.config import ConfigError
    from beamfem import runtime
    runtime.configure()  # the CLI's runtime tuning, in the worker process that runs the stage
    if not task.folder.is_dir():  # laid out by the coordinator: a worker without the shared folder
        raise ConfigError(f"task {task.id}: folder {str(task.folder)!r} does not exist on this worker "
                          f"(host {os.uname().nodename}); the workers need the campaign folder under the same path")
    n = limit_threads(threads)
    t0 = _time.perf_counter()
    try:
        if task.kind == "assemble":
            from pipelines.assemble import assemble
            assemble(task.config, task.folder, realization=task.realization, progress=False)
        elif task.kind == "equilibrate":
            from pipelines.equilibrate import equilibrate
            equilibrate(task.folder, task.config, progress=False)
        else:
            from pipelines.pull import pull
            pull(task.folder, [task.direction], task.config, progress=False)
    except (ConvergenceError, StepError) as err:
        return ("failed", task.id, _time.perf_counter() - t0, n, f"{task.id}: {err}")
    return (task.kind, task.id, _time.perf_counter() - t0, n)
