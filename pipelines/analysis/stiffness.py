"""Force-displacement curves and effective spring constants (paper Fig. 2).

The displacement is the load point's displacement *along the force*, d = u_lp . f_hat (the
work-conjugate of the force magnitude F: dW = F dd).  The effective spring constant is the secant
slope k = Delta F / Delta d, pN/um:

* ``k_low``  from the first two recorded levels, the paper's "first two data points" (static
  pulls' default levels: 0.5 and 1 pN; the paper protocol's ramp, every step recorded: 1 and
  2 pN; the unloaded state is not one of the data points),
* ``k_high`` from the two largest recorded forces (90 and 100 pN; 99 and 100 pN on the ramp).
"""
import numpy as np

from pipelines.analysis.loading import is_axial


def work_conjugate_displacement(pull):
    """(F, d): recorded forces (pN, ascending) and load-point displacement along the force (um)."""
    F = pull.force
    d = np.asarray(pull.levels["load_point_displacement"], float) @ pull.force_direction
    o = np.argsort(F)
    return F[o], d[o]


def secant(F, d, i, j):
    """Delta F / Delta d; NaN if the load point did not move (e.g. a pinned load point)."""
    dd = d[j] - d[i]
    return float((F[j] - F[i]) / dd) if dd != 0 else float("nan")


def spring_constants(pull):
    """{"k_low", "k_high"} (pN/um) of one pull; NaN where fewer than two levels exist."""
    F, d = work_conjugate_displacement(pull)
    if len(F) < 2:
        return {"k_low": float("nan"), "k_high": float("nan")}
    return {"k_low": secant(F, d, 0, 1), "k_high": secant(F, d, -2, -1)}


def stiffness_table(pulls):
    """One row per pull: run, direction, axial, k_low, k_high."""
    rows = []
    for p in pulls:
        rows.append({"run": p.run, "direction": p.direction, "axial": is_axial(p.direction), **spring_constants(p)})
    return rows


def _mean(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else None


def stiffness_summary(rows):
    """Means overall and split axial/transverse (the summary.json keys), plus ratios."""
    out = {}
    for k in ("k_low", "k_high"):
        allv = [r[k] for r in rows]
        ax = [r[k] for r in rows if r["axial"]]
        tr = [r[k] for r in rows if not r["axial"]]
        out[f"{k}_mean"], out[f"{k}_axial_mean"], out[f"{k}_transverse_mean"] = _mean(allv), _mean(ax), _mean(tr)
    a, t = out["k_low_axial_mean"], out["k_low_transverse_mean"]
    out["k_low_axial_over_transverse"] = a / t if a is not None and t else None
    h, l = out["k_high_mean"], out["k_low_mean"]
    out["k_high_over_low"] = h / l if h is not None and l else None
    return out
