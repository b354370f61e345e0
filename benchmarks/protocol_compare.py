"""The pulls of one network under two protocols side by side: per pull the spring constants of the
analysis (``pipelines.analysis.stiffness``: first two and last two recorded levels), the load
point's displacement along the force and the elastic energy at the last level, Newton iterations
and CPU seconds; then the means and ratios of ``netforce analyze``'s summary.

    python benchmarks/protocol_compare.py RUN_A RUN_B [--labels A B]

RUN_A, RUN_B: run directories holding ``pull_<direction>.h5`` of the same network (e.g. the paper
protocol's and the quasi-static one's of realization 0).
"""
import argparse
from pathlib import Path

import numpy as np

from pipelines.analysis.loading import read_pull
from pipelines.analysis.stiffness import stiffness_summary, stiffness_table, work_conjugate_displacement

DIRECTIONS = ("+t", "-t", "+n1", "-n1", "+n2", "-n2")


def pulls(run):
    out = []
    for d in DIRECTIONS:
        path = Path(run) / f"pull_{d}.h5"
        if path.exists():
            out.append(read_pull(path, run=Path(run).name))
    return out


def row(p):
    F, d = work_conjugate_displacement(p)
    lv = p.levels
    return {"levels": len(F), "u_last": float(d[-1]), "E_last": float(np.asarray(lv["elastic_energy"])[-1]),
            "its": int(np.asarray(lv["iterations"]).sum()), "cpu": float(p.attrs.get("cpu_time_total_s", np.nan))}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs=2, type=Path)
    ap.add_argument("--labels", nargs=2, default=None)
    a = ap.parse_args()
    labels = a.labels or [str(r) for r in a.runs]
    print("| protocol | pull | levels | k_low, pN/um | k_high, pN/um | u.f at the last level, um | energy there, aJ | Newton its | CPU s |")
    print("|---|---|---|---|---|---|---|---|---|")
    summaries = []
    for label, run in zip(labels, a.runs):
        ps = pulls(run)
        table = stiffness_table(ps)
        for p, k in zip(ps, table):
            r = row(p)
            print(f"| {label} | {p.direction} | {r['levels']} | {k['k_low']:.3g} | {k['k_high']:.3g} | {r['u_last']:.4f} | "
                  f"{r['E_last']:.2f} | {r['its']} | {r['cpu']:.0f} |")
        summaries.append((label, len(ps), stiffness_summary(table)))
    print()
    print("| protocol | pulls | k_low axial / transverse, pN/um | ratio | k_high / k_low (means) |")
    print("|---|---|---|---|---|")
    for label, n, s in summaries:
        f = {k: ("-" if v is None else f"{v:.3g}") for k, v in s.items()}
        print(f"| {label} | {n} | {f['k_low_axial_mean']} / {f['k_low_transverse_mean']} | "
              f"{f['k_low_axial_over_transverse']} | {f['k_high_over_low']} ({f['k_high_mean']} / {f['k_low_mean']}) |")


if __name__ == "__main__":
    main()
