"""Hard load levels of static pulls: how many step halvings before the pseudo-time relaxation.

    python benchmarks/bench_relax_after_cuts.py RUN_DIR [RUN_DIR ...] [--values 4 1]
                                                [--directions all] [--out FILE.md]
    python benchmarks/bench_relax_after_cuts.py RUN_DIR ... --key max_iter --values 25 12
                                                # any other key of the pull section (YAML values)

A level that Newton cannot reach from the previous equilibrium is usually past a limit point
(snap-through): smaller load steps do not help there, the relaxation does (``_reach_level`` in
``pipelines/pull_continuation.py``).  ``pull.relax_after_cuts`` sets how many halvings are tried first; every
failed attempt costs a mixed solve until it stalls plus an ordinary redo up to ``max_iter``.

For each RUN_DIR (with ``equilibrated.h5``) and each value, every direction is pulled to 100 pN in
a scratch copy (the run directory is not touched), one after the other in this process.  The
table gives Newton iterations used and attempted (the machine-independent cost), wall time, and
the largest difference of u.f over all levels against the first value (same equilibrium path:
~1e-9 um; another branch: visibly more).
"""
import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from beamfem import runtime  # noqa: E402  (the CLI's runtime settings: docs/runtime.md)

runtime.configure()

from pipelines.pull import output_name, pull  # noqa: E402
from pipelines.scene import DIRECTIONS  # noqa: E402


def pull_data(path):
    with h5py.File(path, "r") as f:
        g = f["levels"]
        d = g["load_point_displacement"][:] @ np.asarray(f.attrs["force_direction"])
        return (int(g["iterations"][:].sum()), int(g["iterations_attempted"][:].sum()), d,
                int(f.attrs.get("refinement_rounds", 0)))


def run(run_dir, directions, key, value, scratch):
    work = Path(scratch) / f"{Path(run_dir).name}_{value}"
    work.mkdir(parents=True)
    shutil.copy2(Path(run_dir) / "equilibrated.h5", work / "equilibrated.h5")
    out = {}
    for d in directions:
        t0 = time.perf_counter()
        pull(work, d, config={"pull": {key: value}}, progress=False)
        out[d] = (time.perf_counter() - t0,) + pull_data(work / output_name(d))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="+", type=Path)
    ap.add_argument("--key", default="relax_after_cuts", help="the pull key to vary")
    ap.add_argument("--values", type=yaml.safe_load, nargs="+", default=[4, 1], help="its values (YAML)")
    ap.add_argument("--directions", default="all")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    dirs = list(DIRECTIONS) if args.directions == "all" else args.directions.split(",")
    v0 = args.values[0]
    lines = ["| run | direction | " + " | ".join(f"{args.key}={v}: its used / attempted, wall s" for v in args.values)
             + " | max \\|du.f\\| against " + str(v0) + ", um |", "|---|---|" + "---|" * (len(args.values) + 1)]
    tot = {v: [0, 0, 0.0] for v in args.values}
    with tempfile.TemporaryDirectory(prefix="rac_") as scratch:
        for rd in args.run_dirs:
            res = {v: run(rd, dirs, args.key, v, scratch) for v in args.values}
            for d in dirs:
                cells, du = [], 0.0
                for v in args.values:
                    w, it, ia, u, _ = res[v][d]
                    cells.append(f"{it} / {ia}, {w:.1f}")
                    tot[v][0] += it
                    tot[v][1] += ia
                    tot[v][2] += w
                    du = max(du, float(np.abs(u - res[v0][d][3]).max()))
                lines.append(f"| {rd.name} | {d} | " + " | ".join(cells) + f" | {du:.1e} |")
            print(f"{rd}: done", file=sys.stderr, flush=True)
    lines.append("| **total** | | " + " | ".join(f"**{t[0]} / {t[1]}, {t[2]:.0f}**" for t in tot.values()) + " | |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
