"""The validation table's rows from ``netforce analyze`` summaries, one column per summary, beside
the paper's numbers (docs/validation.md).

    python benchmarks/validation_columns.py SUMMARY.json [SUMMARY.json ...] [--labels A B ...]
"""
import argparse
import json
from pathlib import Path

# (quantity, the paper's number with its line in the paper's LaTeX source, how to read a summary)
ROWS = [
    ("doubly bound crosslinks per network", "2998-3097 (:285)", lambda s: f"{s['n_crosslinks_min']}-{s['n_crosslinks_max']}"),
    ("mean segment between crosslinks, um", "0.56", lambda s: f"{s['mean_segment_length_um']:.3f}"),
    ("k_low axial / transverse", "2.6 (:498)",
     lambda s: f"{s['k_low_axial_over_transverse']:.2f} ({s['k_low_axial_mean']:.3g} / {s['k_low_transverse_mean']:.3g} pN/um)"),
    ("k_high / k_low (means)", "about 10 (:491)",
     lambda s: f"{s['k_high_over_low']:.1f} ({s['k_high_mean']:.3g} / {s['k_low_mean']:.3g} pN/um)"),
    ("k_high transverse vs axial, pN/um", "transverse slightly higher (:502)",
     lambda s: f"{s['k_high_transverse_mean']:.3g} vs {s['k_high_axial_mean']:.3g}"),
    ("axial force, equilibrated, mean +- std, pN", "-0.006 +- 0.1 (:591)",
     lambda s: f"{s['axial_force_equilibrated']['mean']:.4f} +- {s['axial_force_equilibrated']['std']:.3f}"),
    ("axial force at 100 pN, mean +- std, pN", "0.3 +- 1.9 (:593)",
     lambda s: f"{s['axial_force_max']['mean']:.2f} +- {s['axial_force_max']['std']:.2f}"),
    ("skewness, equilibrated -> 100 pN", "increases > 100x (:594)",
     lambda s: f"{s['axial_force_equilibrated']['skewness']:.2f} -> {s['axial_force_max']['skewness']:.1f}"),
    ("chain fraction at 0.01 aJ ~ F^a", "a ~ 0.5 (:683)", lambda s: _exp(s, "vs_force", "0.01")),
    ("chain fraction at 0.1 aJ ~ F^a", "roughly linear (:684)", lambda s: _exp(s, "vs_force", "0.1")),
    ("chain fraction vs threshold at 2 pN ~ E^b", "b ~ -6 (:692)", lambda s: _exp(s, "vs_threshold", "2")),
    ("crosslinks > 8 pN at 100 pN, per pull", "(shown, :673)", lambda s: f"{s['loaded_crosslinks']['mean_count_at_max_force']:.1f}"),
    ("E_eff (continuum fit at 2 pN), Pa", "(linear only at 2 pN, :571)", lambda s: f"{s['continuum_fit']['E_eff_Pa']:.3g}"),
    ("decay length xi at 2, 10, 20, 50, 100 pN, um (elongated scene)", "2.24, 2.99, 3.55, 3.80, 3.67 (:761)",
     lambda s: ", ".join(f"{s['xi_um'][k]:.2f}" for k in ("2", "10", "20", "50", "100"))),
]


def _exp(s, kind, key):
    fit = s["chain_power_laws"][kind].get(key)
    if not fit or fit.get("exponent") is None:
        return "-"
    lo, hi = fit["range"]
    return f"{fit['exponent']:.2f} ({lo:.3g}-{hi:.3g})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("summaries", nargs="+", type=Path)
    ap.add_argument("--labels", nargs="+")
    a = ap.parse_args()
    labels = a.labels or [str(p) for p in a.summaries]
    data = [json.loads(p.read_text()) for p in a.summaries]
    print("| quantity | paper | " + " | ".join(labels) + " |")
    print("|---|---|" + "---|" * len(labels))
    for name, paper, read in ROWS:
        cells = []
        for s in data:
            try:
                cells.append(read(s))
            except (KeyError, TypeError):
                cells.append("-")
        print(f"| {name} | {paper} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
