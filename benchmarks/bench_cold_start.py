"""First run against the second: wall and CPU time with an empty and with a filled numba cache.

    python benchmarks/bench_cold_start.py [TREE ...] [--jobs warmup,assemble,campaign] [--rounds 1]

Each TREE is a checkout of netforce (default: this one; e.g. ``git worktree add /tmp/old <commit>``
for an older commit), run with its own code (``PYTHONPATH`` and working folder the tree).  Each
round runs every job of every tree in turn cold (a fresh, empty ``NUMBA_CACHE_DIR``: every kernel compiled) and
right after it warm (the same cache, filled by the cold run), each in a new output directory, so
that cold and warm runs alternate and share the machine's state of the moment.  Jobs:

* ``assemble``: ``netforce assemble configs/tiny.yaml -o DIR -q``
* ``warmup``: ``netforce warmup -q`` (the compile-once command)
* ``campaign``: ``netforce campaign -o DIR -q`` (the README's main job, the built-in quick scene;
  on a cold cache it runs the warm-up itself before starting its workers)
* ``warmup+campaign``: cold = ``netforce warmup`` then the campaign on the cache it filled, warm =
  the campaign alone (what a campaign that compiles once before starting its workers costs)

Prints one table row per job and round (wall s, CPU s of the children, cold / warm ratios) and the
CPU model and commit.  CPU time is the children's user + system time (``resource.RUSAGE_CHILDREN``).
"""
import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "cli.main"]
JOBS = {"assemble": [["assemble", "configs/tiny.yaml", "-o", "{out}", "-q"]],
        "warmup": [["warmup", "-q"]],
        "campaign": [["campaign", "-o", "{out}", "-q"]]}


def cpu_children():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(tree, commands, cache, out):
    """(wall s, CPU s) of ``commands`` of ``tree`` run one after the other with NUMBA_CACHE_DIR =
    ``cache``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(tree))
    t0, c0 = time.perf_counter(), cpu_children()
    for cmd in commands:
        subprocess.run(CLI + [a.format(out=out) for a in cmd], cwd=tree, env=env, check=True,
                       stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0, cpu_children() - c0


def measure(tree, job, tmp):
    cache = Path(tempfile.mkdtemp(dir=tmp, prefix="cache-"))
    if job == "warmup+campaign":
        cold = run(tree, JOBS["warmup"] + JOBS["campaign"], cache, Path(tmp) / f"c-{cache.name}")
        warm = run(tree, JOBS["campaign"], cache, Path(tmp) / f"w-{cache.name}")
    else:
        cold = run(tree, JOBS[job], cache, Path(tmp) / f"c-{cache.name}")
        warm = run(tree, JOBS[job], cache, Path(tmp) / f"w-{cache.name}")
    return cold, warm


def machine():
    model = next((line.split(":", 1)[1].strip() for line in subprocess.run(["lscpu"], capture_output=True,
                 text=True).stdout.splitlines() if line.startswith("Model name")), "unknown")
    return model, os.cpu_count()


def commit(tree):
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tree, capture_output=True, text=True)
    return out.stdout.strip() or "(no git)"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="*", type=Path, default=[ROOT])
    ap.add_argument("--jobs", default="warmup,assemble,campaign")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args()
    trees = [t.resolve() for t in args.trees]
    model, cores = machine()
    print(f"CPU: {model}, {cores} cores; load average {os.getloadavg()[0]:.1f} at the start")
    for t in trees:
        print(f"tree {t}: commit {commit(t)}")
    print("| job | tree | round | cold wall | cold CPU | warm wall | warm CPU | wall cold / warm | CPU cold / warm |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for job in args.jobs.split(","):
                for t in trees:
                    (cw, cc), (ww, wc) = measure(t, job, tmp)
                    print(f"| {job} | {t.name} | {r} | {cw:.1f} | {cc:.1f} | {ww:.1f} | {wc:.1f} | {cw / ww:.2f} | "
                          f"{cc / wc:.2f} |", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
