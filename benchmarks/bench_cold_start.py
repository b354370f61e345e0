"""First run against the second: wall and CPU time with an empty and with a filled numba cache.

    python benchmarks/bench_cold_start.py [--jobs assemble,warmup,campaign,warmup+campaign] [--rounds 1]

Each round runs every job cold (a fresh, empty ``NUMBA_CACHE_DIR``: every kernel compiled) and
right after it warm (the same cache, filled by the cold run), each in a new output directory, so
that cold and warm runs alternate and share the machine's state of the moment.  Jobs:

* ``assemble``: ``netforce assemble configs/tiny.yaml -o DIR -q``
* ``warmup``: ``netforce warmup -q`` (the compile-once command)
* ``campaign``: ``netforce campaign -o DIR -q`` (the README's main job, the built-in quick scene)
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


def run(commands, cache, out):
    """(wall s, CPU s) of ``commands`` run one after the other with NUMBA_CACHE_DIR = ``cache``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    t0, c0 = time.perf_counter(), cpu_children()
    for cmd in commands:
        subprocess.run(CLI + [a.format(out=out) for a in cmd], cwd=ROOT, env=env, check=True,
                       stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0, cpu_children() - c0


def measure(job, tmp):
    cache = Path(tempfile.mkdtemp(dir=tmp, prefix="cache-"))
    if job == "warmup+campaign":
        cold = run(JOBS["warmup"] + JOBS["campaign"], cache, Path(tmp) / f"c-{cache.name}")
        warm = run(JOBS["campaign"], cache, Path(tmp) / f"w-{cache.name}")
    else:
        cold = run(JOBS[job], cache, Path(tmp) / f"c-{cache.name}")
        warm = run(JOBS[job], cache, Path(tmp) / f"w-{cache.name}")
    return cold, warm


def machine():
    model = next((line.split(":", 1)[1].strip() for line in subprocess.run(["lscpu"], capture_output=True,
                 text=True).stdout.splitlines() if line.startswith("Model name")), "unknown")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    return model, commit.strip(), os.cpu_count()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", default="assemble,campaign,warmup+campaign")
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args()
    model, commit, cores = machine()
    print(f"CPU: {model}, {cores} cores; commit {commit}; load average {os.getloadavg()[0]:.1f} at the start")
    print(f"{'job':<18} {'round':>5} {'cold wall':>10} {'cold CPU':>9} {'warm wall':>10} {'warm CPU':>9} "
          f"{'wall ratio':>10} {'CPU ratio':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for job in args.jobs.split(","):
                (cw, cc), (ww, wc) = measure(job, tmp)
                print(f"{job:<18} {r:>5} {cw:>10.1f} {cc:>9.1f} {ww:>10.1f} {wc:>9.1f} {cw / ww:>10.2f} "
                      f"{cc / wc:>9.2f}", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
