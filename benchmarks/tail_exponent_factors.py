"""The chain-fraction tail f ~ E^b: which analysis choice moves the exponent, one at a time.

    python benchmarks/tail_exponent_factors.py CAMPAIGN_DIR [CAMPAIGN_DIR ...] [--forces 20,100]

For the pulls of each campaign folder (``rNNN/pull_*.h5``), the exponent b of the fraction of
filament length in elements above E_th, against E_th, fitted (log-log least squares on the
analysis' threshold grid, 1e-4 to 1e2 aJ, 61 points) over the last decade of thresholds with a
resolved fraction (``--windows``: other widths, e.g. 0.3 for its last factor 2), at each force, under:

* element measure: ``assembly`` (the paper's 1 um elements: sub-element energies summed) or
  ``solved`` (the refined elements the pull solved);
* pooling: the fit to the mean curve over all pulls (``pooled``), or the median of the fits to
  each pull's own curve (``per pull``, how the paper reads its figure);
* fraction floor: the tail ends where the fraction is > 0 (``> 0``) or where it is at least one
  element of one pull (``1 element``, ``chains.resolution``).

Prints one row per (folder, force, measure, pooling, floor) with b, its range in aJ, and for the
per-pull rows the spread (min..max) of the pulls' exponents.  Analysis only: reads the files.
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def tail_fit(chains, grid, curve, floor, decades=1.0):
    lo, hi = chains.tail_range(grid, curve, decades=decades, floor=floor)
    return None if lo is None else chains.power_law_fit(grid, curve, lo, hi, floor)


def rows_for(root, forces, decades=1.0):
    from pipelines.analysis import chains
    from pipelines.analysis.loading import load_campaign
    grid = chains.threshold_grid()
    out = []
    for measure in ("assembly", "solved"):
        pulls = load_campaign(root, measure).pulls
        for F in forces:
            curves = [(p, c) for p in pulls for c in [chains.fraction_vs_threshold(p, F, grid)] if c is not None]
            if not curves:
                continue
            for floor_name in ("> 0", "1 element"):
                res = [chains.resolution(p) if floor_name == "1 element" else 0.0 for p, _ in curves]
                fit = tail_fit(chains, grid, np.mean([c for _, c in curves], axis=0), float(np.median(res)), decades)
                out.append((F, measure, "pooled", floor_name, fit, None, len(curves)))
                each = [tail_fit(chains, grid, c, r, decades) for (_, c), r in zip(curves, res)]
                b = [f["exponent"] for f in each if f is not None]
                med = {"exponent": float(np.median(b)), "range": [np.median([f["range"][0] for f in each if f]),
                                                                   np.median([f["range"][1] for f in each if f])]} if b else None
                out.append((F, measure, "per pull", floor_name, med, (min(b), max(b)) if b else None, len(b)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("roots", nargs="+", type=Path)
    ap.add_argument("--forces", default="20,100")
    ap.add_argument("--windows", default="1",
                    help="fit windows, in decades of threshold below the tail's end (0.3: its last factor 2)")
    a = ap.parse_args(argv)
    forces = [float(x) for x in a.forces.split(",")]
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    print(f"commit {commit.strip()}; {os.cpu_count()} cores (analysis only)")
    print("| folder | window, decades | F, pN | measure | pooling | floor | b | range, aJ | per-pull spread | fits |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for root in a.roots:
        for w in [float(x) for x in a.windows.split(",")]:
            for F, measure, pooling, floor, fit, spread, n in rows_for(root, forces, w):
                _row(root, w, F, measure, pooling, floor, fit, spread, n)


def _row(root, w, F, measure, pooling, floor, fit, spread, n):
    """One table row: b, its range and, for per-pull rows, the pulls' spread."""
    b = f"{fit['exponent']:.2f}" if fit else "-"
    rng = f"{fit['range'][0]:.3g}-{fit['range'][1]:.3g}" if fit else "-"
    sp = f"{spread[0]:.2f}..{spread[1]:.2f}" if spread else ""
    print(f"| {root.name} | {w:g} | {F:g} | {measure} | {pooling} | {floor} | {b} | {rng} | {sp} | {n} |", flush=True)


if __name__ == "__main__":
    main()
