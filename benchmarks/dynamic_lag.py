"""Low-force spring constants of the paper's dynamic ramp against the static continuation.

    python benchmarks/dynamic_lag.py RUN_DIR [RUN_DIR ...] [--dt 0.01 0.001] [--rate 100]
                                     [--directions +t,-t,+n1,-n1,+n2,-n2] [--out FILE.md]

The paper ramps the point force linearly to 100 pN over 1 s (rate 100 pN/s) with implicit Euler
steps of dt = 0.01 s and the filaments' viscous drag; the first data points lie 5-20 ms into the
ramp.  netforce's default is the static continuation (no drag, no lag).  For every RUN_DIR (one
with ``equilibrated.h5`` and, for the comparison, the static ``pull_<d>.h5`` files of a campaign)
this runs ``netforce pull --mode dynamic`` over only the first levels (0.5, 1, 2 pN; the ramp time
set so that the rate is ``--rate``) in a scratch copy, for each ``--dt``, and tabulates the
secant slopes k = dF / d(u . f_hat) between 0.5 and 1 pN (``netforce analyze``'s k_low) and
between 1 and 2 pN, static against dynamic.  The run directory's own files are not touched.
"""
import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipelines.pull import output_name, pull  # noqa: E402

LEVELS = (0.5, 1.0, 2.0)


def slopes(path):
    """(k between levels 0.5-1 pN, k between 1-2 pN) in pN/um of a pull file, or (nan, nan)."""
    if not Path(path).exists():
        return np.nan, np.nan
    with h5py.File(path, "r") as f:
        g = f["levels"]
        F = g["force_pN"][:]
        d = g["load_point_displacement"][:] @ np.asarray(f.attrs["force_direction"])
    ks = []
    for a, b in ((0.5, 1.0), (1.0, 2.0)):
        ia, ib = np.flatnonzero(np.isclose(F, a)), np.flatnonzero(np.isclose(F, b))
        ks.append((b - a) / (d[ib[0]] - d[ia[0]]) if len(ia) and len(ib) else np.nan)
    return tuple(ks)


def dynamic_pulls(run_dir, directions, dt, rate, scratch):
    """Dynamic short ramps of ``directions`` from a copy of run_dir's equilibrium; {d: (k1, k2)}, wall s."""
    work = Path(scratch) / f"{Path(run_dir).name}_dt{dt:g}"
    work.mkdir(parents=True, exist_ok=True)
    shutil.copy2(Path(run_dir) / "equilibrated.h5", work / "equilibrated.h5")
    cfg = {"pull": {"mode": "dynamic", "levels": list(LEVELS), "ramp_time": LEVELS[-1] / rate, "dt": dt}}
    t0 = time.perf_counter()
    pull(work, directions, config=cfg, progress=False)
    wall = time.perf_counter() - t0
    return {d: slopes(work / output_name(d)) for d in directions}, wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dirs", nargs="+", type=Path)
    ap.add_argument("--dt", type=float, nargs="+", default=[0.01])
    ap.add_argument("--rate", type=float, default=100.0, help="force rate, pN/s (the paper's: 100)")
    ap.add_argument("--directions", default="+t,-t,+n1,-n1,+n2,-n2")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    dirs = args.directions.split(",")
    lines = [f"| run | direction | static k 0.5-1 / 1-2 pN | "
             + " | ".join(f"dynamic dt={dt:g} s k 0.5-1 / 1-2 pN" for dt in args.dt) + " |",
             "|---|---|---|" + "---|" * len(args.dt)]
    ratios = {dt: [] for dt in args.dt}
    walls = {dt: [] for dt in args.dt}
    with tempfile.TemporaryDirectory(prefix="dynlag_") as scratch:
        for rd in args.run_dirs:
            dyn = {}
            for dt in args.dt:
                dyn[dt], w = dynamic_pulls(rd, dirs, dt, args.rate, scratch)
                walls[dt].append(w / len(dirs))
                print(f"{rd.name} dt={dt:g}: {w:.0f} s for {len(dirs)} pulls", file=sys.stderr, flush=True)
            for d in dirs:
                st = slopes(rd / output_name(d))
                cells = [f"{st[0]:.3g} / {st[1]:.3g}"]
                for dt in args.dt:
                    k = dyn[dt][d]
                    cells.append(f"{k[0]:.3g} / {k[1]:.3g}")
                    ratios[dt].append(k[0] / st[0])
                lines.append(f"| {rd.name} | {d} | " + " | ".join(cells) + " |")
    lines.append("")
    for dt in args.dt:
        r = np.array(ratios[dt])
        r = r[np.isfinite(r)]
        if r.size:
            lines.append(f"dt = {dt:g} s: dynamic / static k (0.5-1 pN) median {np.median(r):.2f}, range "
                         f"{r.min():.2f}-{r.max():.2f} over {r.size} pulls; {np.median(walls[dt]):.0f} s wall per pull")
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
