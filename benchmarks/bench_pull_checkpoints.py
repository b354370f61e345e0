"""A pull with its partial checkpoint after every level against the default cadence (at most every
``checkpoint.interval_s()``, 60 s), side by side, each in its own process on one thread.

    python benchmarks/bench_pull_checkpoints.py RUN_DIR [--direction +t] [--mode dynamic] [--repeats 1]

RUN_DIR holds an equilibrated network (``equilibrated.h5``); the pulls write into copies of it.
Prints one row per variant: CPU seconds (median over the repeats), Newton iterations, partial
writes, and the largest difference of the recorded load-point displacements from the first
variant's (the cadence must not change the result).
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DRIVER = """
import sys, time
from pipelines import checkpoint
from pipelines.pull import pull
calls = []
real = checkpoint._write_bytes
checkpoint._write_bytes = lambda path, data: (calls.append(str(path)), real(path, data))
c0 = time.process_time()
pull(sys.argv[1], [sys.argv[2]], {"pull": {"mode": sys.argv[3]}}, progress=False)
print(time.process_time() - c0, sum(".partial." in c for c in calls))
"""


def run(src, direction, mode, interval):
    with tempfile.TemporaryDirectory(dir=src.parent) as tmp:
        d = Path(tmp)
        for name in ("equilibrated.h5", "refined_near.h5"):
            if (src / name).exists():
                shutil.copy(src / name, d)
        env = dict(os.environ, NUMBA_NUM_THREADS="1", MKL_NUM_THREADS="1", OMP_NUM_THREADS="1")
        if interval is not None:
            env["NETFORCE_CHECKPOINT_INTERVAL_S"] = interval
        out = subprocess.run([sys.executable, "-c", DRIVER, str(d), direction, mode], cwd=ROOT, env=env,
                             capture_output=True, text=True, check=True).stdout.split()
        with h5py.File(d / f"pull_{direction}.h5") as f:
            L = f["levels"]
            u = L["load_point_displacement"][:] @ f.attrs["force_direction"]
            its = int(L["iterations"][:].sum())
    return float(out[0]), int(out[1]), its, u


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--direction", default="+t")
    ap.add_argument("--mode", default="dynamic", choices=("static", "dynamic"))
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args()
    variants = (("every level", "0"), ("default (60 s)", None))
    print(f"| partial checkpoint | CPU s (median of {a.repeats}) | Newton iterations | partial writes | max |du.f| vs first, um |")
    print("|---|---|---|---|---|")
    first = None
    for name, interval in variants:
        rows = [run(a.run_dir.resolve(), a.direction, a.mode, interval) for _ in range(a.repeats)]
        cpu = statistics.median(r[0] for r in rows)
        u = rows[0][3]
        first = u if first is None else first
        print(f"| {name} | {cpu:.1f} | {rows[0][2]} | {rows[0][1]} | {np.abs(u - first).max():.1e} |", flush=True)


if __name__ == "__main__":
    main()
