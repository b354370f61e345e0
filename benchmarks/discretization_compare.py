"""The pulls of one network at two discretizations, per pull: how far each got, its run time, the
load-point displacement along the force at the first three recorded levels (0.5, 1 and 2 pN of a
static pull, 1, 2 and 3 pN of the ramp) and k_low (docs/validation.md, "The
paper's discretization").

    python benchmarks/discretization_compare.py RUN_A RUN_B [--labels A B]

RUN_A, RUN_B: run directories of the same network and load point (e.g. realization 0 equilibrated
with ``benchmarks/scenes/paper_elements.yaml`` and at the scene's discretization).  A pull that
stopped short of its last level is read from its partial checkpoint (``pull_D.partial.h5``: the
levels it reached).  k_low is the analysis' secant from the first two recorded levels
(``pipelines.analysis.stiffness``); the means are over the axial (+t, -t) and the transverse
pulls.
"""
import argparse
import sys
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DIRECTIONS = ("+t", "-t", "+n1", "-n1", "+n2", "-n2")


def read(run, d):
    """(forces, levels' displacement vectors, wall s at the last level, iterations, complete) of one pull."""
    for name, complete in ((f"pull_{d}.h5", True), (f"pull_{d}.partial.h5", False)):
        p = run / name
        if p.exists():
            with h5py.File(p, "r") as h:
                L = h["levels"]
                return (L["force_pN"][:], L["load_point_displacement"][:], float(L["wall_time_s"][-1]),
                        int(L["iterations_attempted"][:].sum()), complete)
    return None


def direction_of(run, d):
    """The unit force direction of pull d (a complete pull file stores it)."""
    with h5py.File(run / f"pull_{d}.h5", "r") as h:
        return h.attrs["force_direction"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs=2)
    ap.add_argument("--labels", nargs=2, default=("A", "B"))
    a = ap.parse_args(argv)
    la, lb = a.labels
    print(f"| pull | last level, pN ({la} / {lb}) | wall s to it | Newton its to it | u.f at the first three levels, um ({la}) | ({lb}) | k_low, pN/um ({la} / {lb}) |")
    print("|---|---|---|---|---|---|---|")
    k = {la: {}, lb: {}}
    for d in DIRECTIONS:
        got = [read(r, d) for r in a.runs]
        if any(g is None for g in got):
            continue
        v = direction_of(next(r for r in a.runs[::-1] if (r / f"pull_{d}.h5").exists()), d)
        cells = []
        for lab, (F, U, wall, its, complete) in zip((la, lb), got):
            u = U @ v
            k[lab][d] = (F[1] - F[0]) / (u[1] - u[0])
            cells.append((f"{F.max():g}" + ("" if complete else " (stopped)"), f"{wall:.0f}", f"{its}",
                          ", ".join(f"{x:.3f}" for x in u[:3])))
        print(f"| {d} | {cells[0][0]} / {cells[1][0]} | {cells[0][1]} / {cells[1][1]} | {cells[0][2]} / {cells[1][2]} | "
              f"{cells[0][3]} | {cells[1][3]} | {k[la][d]:.2f} / {k[lb][d]:.2f} |")
    for lab in (la, lb):
        ax = [x for d, x in k[lab].items() if d.endswith("t")]
        tr = [x for d, x in k[lab].items() if not d.endswith("t")]
        print(f"{lab}: k_low mean {np.mean(list(k[lab].values())):.2f} pN/um (axial {np.mean(ax):.2f}, transverse "
              f"{np.mean(tr):.2f}); axial / transverse {np.mean(ax) / np.mean(tr):.2f}")


if __name__ == "__main__":
    main()
