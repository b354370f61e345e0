"""The README's first command on a fresh checkout: install, compile, main job; then the main job again.

    python benchmarks/bench_first_run.py [--keep DIR]

Clones this repository's HEAD into a temporary folder (no kernel cache: every numba kernel is
compiled), runs the README's install-and-run command there step by step, timing each --
``python -m pip install -e .`` (the dependencies already installed: their download is not
timed), ``netforce warmup``, ``netforce campaign -o runs/quick`` -- and then the campaign a second
time into another folder (warm: the first run's cache).  Prints wall and CPU seconds (children's
user + system) per step, the first campaign over the second and install + first run over the
second, with the CPU model and commit.  At the end the editable install points at this tree again.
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


def cpu_children():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(cmd, cwd):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # the checkout's own __pycache__
    t0, c0 = time.perf_counter(), cpu_children()
    subprocess.run(cmd, cwd=cwd, env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0, cpu_children() - c0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", type=Path, help="clone into this folder and keep it")
    a = ap.parse_args()
    model = next((line.split(":", 1)[1].strip() for line in subprocess.run(["lscpu"], capture_output=True,
                 text=True).stdout.splitlines() if line.startswith("Model name")), "unknown")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    print(f"CPU: {model}, {os.cpu_count()} cores; commit {commit.strip()}; load {os.getloadavg()[0]:.1f} at the start")
    tmp = None if a.keep else tempfile.TemporaryDirectory()
    where = a.keep or Path(tmp.name) / "netforce"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(where)], check=True)
    netforce = str(Path(sys.executable).with_name("netforce"))
    rows = []
    try:
        rows.append(("python -m pip install -e .", timed([sys.executable, "-m", "pip", "install", "-q", "-e", "."], where)))
        rows.append(("netforce warmup", timed([netforce, "warmup", "-q"], where)))
        rows.append(("netforce campaign -o runs/quick (first)", timed([netforce, "campaign", "-o", "runs/quick", "-q"],
                                                                       where)))
        rows.append(("netforce campaign -o runs/again (second)", timed([netforce, "campaign", "-o", "runs/again", "-q"],
                                                                        where)))
    finally:
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", "-e", str(ROOT), "--no-deps"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if tmp is not None:
            tmp.cleanup()
    print("| step | wall s | CPU s |\n|---|---|---|")
    for name, (w, c) in rows:
        print(f"| {name} | {w:.1f} | {c:.1f} |")
    install = rows[0][1][0] + rows[1][1][0]
    first, second = rows[2][1][0], rows[3][1][0]
    print(f"\ninstall (pip + warmup) {install:.1f} s wall; first campaign / second {first / second:.2f}; "
          f"(install + first) / second {(install + first) / second:.2f}; load {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
