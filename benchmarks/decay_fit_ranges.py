"""Decay lengths of the mean tension profile (the elongated scene) for several fit ranges.

    python benchmarks/decay_fit_ranges.py runs/elongated_campaign

The paper does not state its fit range; ``pipelines.analysis.decay`` fits from the load point to
where the mean falls below 2 % of F.  Prints a markdown table: xi (um) fitted over 0-2.5, 0-5 and
0-10 um and over the default range, against the paper's values.
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pipelines.analysis.loading import load_campaign
from pipelines.analysis.decay import tension_decay

PAPER_XI_UM = {2: 2.24, 10: 2.99, 20: 3.55, 50: 3.80, 100: 3.67}  # paper.tex :761


def main(root):
    c = load_campaign(root)
    td = tension_decay(c.pulls)
    rows = {}
    for F, r in td.items():
        d, m = r["d"], r["mean"]
        out = {"floor": r["fit"]["xi_um"], "floor_range": r["fit"]["fit_range_um"][1]}
        for dmax in (2.5, 5.0, 10.0):
            k = (d <= dmax) & (m > 0)
            s, _ = np.polyfit(d[k], np.log(m[k]), 1)
            out[f"0-{dmax:g}"] = -1 / s
        rows[F] = out
    print(f"{len(c.pulls)} pulls")
    print("| F (pN) | paper | 0-2.5 um | 0-5 um | 0-10 um | 0 to the 2 % floor (default) |")
    print("|---|---|---|---|---|---|")
    for F, o in rows.items():
        print(f"| {F} | {PAPER_XI_UM[F]} | {o['0-2.5']:.2f} | {o['0-5']:.2f} | {o['0-10']:.2f} | {o['floor']:.2f} (0-{o['floor_range']:.1f} um) |")


if __name__ == "__main__":
    main(sys.argv[1])
