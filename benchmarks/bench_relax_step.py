"""The relaxation's pseudo-time step, implicit against descent, on whole static pulls and static
equilibrations: run time against answer, side by side.

    python benchmarks/bench_relax_step.py OUT RUN_DIR [RUN_DIR ...] [--directions +t,-t,...]
           [--variants implicit,descent] [--set 'numerics: {pull: {tol_res: 1.0e-8}}'] [--equilibrate]
           [--jobs 2]

Every RUN_DIR holds an ``equilibrated.h5`` (and, with ``--equilibrate``, an ``assembled.h5``).  For
every variant (``numerics.pull.relax_step`` and ``numerics.equilibrate.relax_step``) and run, a
folder ``OUT/<variant>/<run k>`` gets the run's files linked; ``netforce pull`` (and ``netforce
equilibrate --method static --force``) run there, each task in its own process with one
numba/MKL thread, ``--jobs`` at a time (the variants of one task side by side).  ``--set``: YAML
merged into every task's ``-c`` override (the settings of the pulls measured).

Printed per pull: CPU seconds (the process's user + system time, compile cache warm), Newton
iterations attempted (``levels/iterations_attempted`` summed) per variant, and against the first
variant the largest relative difference of the load point's displacement along the force over
all levels and of the elastic energy at the last level; then the median and total CPU seconds
per variant and their ratios.  Equilibrations: CPU s, iterations, elastic energy, the largest
node distance.
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
THREADS = {"NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def machine():
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    return next((ln.split(":", 1)[1].strip() for ln in out.splitlines() if ln.startswith("Model name")), "?")


def commit():
    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()


def deep_merge(a, b):
    out = dict(a)
    for k, v in b.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def prepare(out, runs, variants, extra, equilibrate):
    """The folders, their linked inputs and ``-c`` overrides: {(variant, k): folder}."""
    dirs = {}
    for v in variants:
        for k, run in enumerate(runs):
            d = out / v / f"run{k}"
            d.mkdir(parents=True, exist_ok=True)
            for name in ("equilibrated.h5",) + (("assembled.h5",) if equilibrate else ()):
                link = d / name
                if not link.exists():
                    link.symlink_to((run / name).resolve())
            cfg = deep_merge(extra, {"numerics": {"pull": {"relax_step": v}, "equilibrate": {"relax_step": v}}})
            (d / "override.yaml").write_text(yaml.safe_dump(cfg))
            dirs[v, k] = d
    return dirs


def run_tasks(tasks, jobs):
    """Run ``tasks`` ([(key, argv)]) ``jobs`` at a time; {key: CPU s of the process}."""
    env = {**os.environ, **THREADS}
    pending, running, cpu = list(tasks), {}, {}
    while pending or running:
        while pending and len(running) < jobs:
            key, argv = pending.pop(0)
            running[subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL).pid] = key
        pid, status, usage = os.wait4(-1, 0)
        if pid in running:
            key = running.pop(pid)
            cpu[key] = usage.ru_utime + usage.ru_stime
            if status != 0:
                print(f"task {key} exited with status {status >> 8}", file=sys.stderr)
                cpu[key] = float("nan")
    return cpu


def pull_answer(path):
    """(u.f at every level, elastic energy at the last, iterations attempted) of a pull file."""
    with h5py.File(path, "r") as f:
        lv = f["levels"]
        uf = lv["load_point_displacement"][()] @ f.attrs["force_direction"]
        return uf, float(lv["elastic_energy"][-1]), int(lv["iterations_attempted"][()].sum())


def pulls(dirs, variants, runs, directions, jobs):
    cli = [sys.executable, "-m", "cli.main"]
    tasks = [((v, k, d), cli + ["pull", str(dirs[v, k]), f"--direction={d}", "-q", "--force", "-c",
                                str(dirs[v, k] / "override.yaml")])
             for k in range(len(runs)) for d in directions for v in variants]
    cpu = run_tasks(tasks, jobs)
    print(f"| run | direction | " + " | ".join(f"{v} CPU s (its)" for v in variants)
          + " | max rel. diff u.f | rel. diff energy at 100 pN |")
    print("|---|---|" + "---|" * len(variants) + "---|---|")
    for k in range(len(runs)):
        for d in directions:
            ans = {v: pull_answer(dirs[v, k] / f"pull_{d}.h5") for v in variants}
            ref = ans[variants[0]]
            cells = " | ".join(f"{cpu[v, k, d]:.1f} ({ans[v][2]})" for v in variants)
            duf = max(float(np.max(np.abs(ans[v][0] - ref[0]) / np.maximum(np.abs(ref[0]), 1e-12)))
                      for v in variants)
            de = max(abs(ans[v][1] - ref[1]) / abs(ref[1]) for v in variants)
            print(f"| {k} | {d} | {cells} | {duf:.1e} | {de:.1e} |")
    for v in variants:
        t = [cpu[v, k, d] for k in range(len(runs)) for d in directions]
        t0 = [cpu[variants[0], k, d] for k in range(len(runs)) for d in directions]
        print(f"{v}: median {np.median(t):.1f} CPU s, total {np.sum(t):.1f}, max {np.max(t):.1f}; "
              f"median ratio to {variants[0]} {np.median(np.array(t) / np.array(t0)):.2f}, "
              f"total ratio {np.sum(t) / np.sum(t0):.2f}")


def equilibrations(dirs, variants, runs, jobs):
    cli = [sys.executable, "-m", "cli.main"]
    tasks = [((v, k), cli + ["equilibrate", str(dirs[v, k]), "--method=static", "-q", "--force", "-c",
                             str(dirs[v, k] / "override.yaml")]) for k in range(len(runs)) for v in variants]
    for v, k in [t[0] for t in tasks]:  # the pulls' input is linked: equilibrate writes its own file
        link = dirs[v, k] / "equilibrated.h5"
        if link.is_symlink():
            link.unlink()
    cpu = run_tasks(tasks, jobs)
    print("| run | variant | CPU s | iterations | elastic energy, aJ | max node distance to the first, um |")
    print("|---|---|---|---|---|---|")
    for k in range(len(runs)):
        ref = None
        for v in variants:
            with h5py.File(dirs[v, k] / "equilibrated.h5", "r") as f:
                r = f["filaments/node_position"][()]
                a = f.attrs
                ref = r if ref is None else ref
                print(f"| {k} | {v} | {cpu[v, k]:.1f} | {a['iterations']} | {a['elastic_energy_aJ']:.10f} | "
                      f"{np.abs(r - ref).max():.1e} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--directions", default="+t,-t,+n1,-n1,+n2,-n2")
    ap.add_argument("--variants", default="implicit,descent")
    ap.add_argument("--set", type=yaml.safe_load, default={})
    ap.add_argument("--equilibrate", action="store_true", help="static equilibrations instead of pulls")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    variants = a.variants.split(",")
    print(f"machine {machine()}, commit {commit()}, {time.strftime('%Y-%m-%d %H:%M')}, jobs {a.jobs}, "
          f"one thread per task; --set {a.set}", flush=True)
    dirs = prepare(a.out, a.runs, variants, a.set, a.equilibrate)
    if a.equilibrate:
        equilibrations(dirs, variants, a.runs, a.jobs)
    else:
        pulls(dirs, variants, a.runs, a.directions.split(","), a.jobs)


if __name__ == "__main__":
    main()
