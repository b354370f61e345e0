"""Where a whole assembly's time goes: cProfile of ``pipelines.assemble.assemble``, as a table.

    python benchmarks/profile_assemble.py [configs/paper.yaml] [--top 25] [--out runs/prof/asm]

Runs the scene's full assembly (realization 0) in a scratch directory (or ``--out``) under
cProfile and prints the wall and CPU time and the functions with the largest own time (cProfile's
``tottime``: compiled kernels and C calls are leaves, so their time is theirs alone), with call
counts and the share of the wall time.  cProfile adds ~2 % at paper scale (a few million Python
calls); compare runs of this script with each other, and end-to-end times with ``/usr/bin/time
netforce assemble``.
"""
from beamfem import runtime  # first: the runtime settings precede numpy's import
runtime.configure()

import argparse
import cProfile
import pstats
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", default=str(ROOT / "configs" / "paper.yaml"))
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--out", type=Path, default=None, help="run directory to keep (default: a scratch one)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from pipelines.assemble import assemble
    from pipelines.config import load_yaml

    cfg = load_yaml(args.config)
    tmp = None
    if args.out is None:
        tmp = tempfile.mkdtemp()
        out = Path(tmp)
    else:
        out = args.out
        shutil.rmtree(out, ignore_errors=True)
    prof = cProfile.Profile()
    w0, c0 = time.perf_counter(), time.process_time()
    prof.enable()
    assemble(cfg, out, 0, progress=False)
    prof.disable()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    if tmp is not None:
        shutil.rmtree(tmp, ignore_errors=True)
    stats = pstats.Stats(prof)
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:args.top]
    print(f"\n{args.config}: wall {wall:.1f} s, CPU {cpu:.1f} s (under cProfile)\n")
    print("| function | calls | own s | share of wall |")
    print("|---|---|---|---|")
    for (file, line, name), (_, calls, own, _, _) in rows:
        where = f"{Path(file).name}:{line}({name})" if line else name
        print(f"| `{where}` | {calls} | {own:.1f} | {100 * own / wall:.0f} % |")


if __name__ == "__main__":
    main()
