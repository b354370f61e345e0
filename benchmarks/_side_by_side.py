"""Helpers of the side-by-side variant benchmarks (``bench_*_variants.py``, ``bench_pull_tolerance.py``):
the ``name=value`` argument, the machine and commit lines, and one CLI command in its own process
with one numba / MKL thread and its CPU seconds."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ONE_THREAD = {"NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def pair(text):
    """``name=value`` -> (name, value)."""
    name, _, value = text.partition("=")
    return name, value


def machine():
    """``lscpu``'s model name."""
    out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    return next((l.split(":", 1)[1].strip() for l in out.splitlines() if l.startswith("Model name")), "?")


def commit(tree=ROOT):
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tree, capture_output=True, text=True).stdout.strip()


def run_cli(args, code, log):
    """``python -m cli.main ARGS`` with the checkout at ``code`` (cwd, so its packages come first), one
    thread, output to ``log``; returns (exit status, CPU seconds of the process)."""
    with open(log, "w") as f:
        p = subprocess.Popen([sys.executable, "-m", "cli.main", *map(str, args)], cwd=code,
                             env={**os.environ, **ONE_THREAD}, stdout=f, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(p.pid, 0)
    return status, usage.ru_utime + usage.ru_stime


def add_variant_args(ap):
    """``--variants name=VALUE ...``, ``--code name=PATH ...`` and ``--jobs`` on an argparse parser."""
    ap.add_argument("--variants", type=pair, nargs="+", required=True)
    ap.add_argument("--code", type=pair, nargs="*", default=[], help="name=PATH: run that variant with the checkout at PATH")
    ap.add_argument("--jobs", type=int, default=2)


def run_variants(args, one):
    """``one(name, value, code)`` for every variant of parsed ``args``, ``args.jobs`` at a time, with
    the variant's checkout (``--code``) or this one."""
    from concurrent.futures import ThreadPoolExecutor
    code = dict(args.code)
    with ThreadPoolExecutor(args.jobs) as pool:
        list(pool.map(lambda v: one(v[0], v[1], code.get(v[0], str(ROOT))), args.variants))
    return code
