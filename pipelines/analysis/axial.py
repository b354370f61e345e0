"""Axial force N at element centres (paper Fig. 5).

Two pooled samples over a campaign: the *equilibrated* state (``reference/element_axial_force``,
taken once per realization: all pulls of a realization share it) and the *largest force* of every
pull (``levels/element_axial_force`` at the largest recorded force, all elements of the network, pooled
over all pulls).  Tension is positive.  Statistics: mean, population standard deviation (ddof 0),
median and the (biased, Fisher-Pearson) sample skewness m3 / m2^(3/2).  One sample per element of
the pull's element measure (``Pull.measure``: by default the assembly's elements, each the
length-weighted mean over its sub-elements; ``pipelines/analysis/measure.py``).
"""
import numpy as np


def distribution_stats(x):
    """{mean, std, median, skewness} of a sample (pN)."""
    x = np.asarray(x, float).ravel()
    if len(x) == 0:
        return {"mean": None, "std": None, "median": None, "skewness": None, "n": 0}
    m = x.mean()
    m2 = ((x - m) ** 2).mean()
    m3 = ((x - m) ** 3).mean()
    return {"mean": float(m), "std": float(np.sqrt(m2)), "median": float(np.median(x)),
            "skewness": float(m3 / m2 ** 1.5) if m2 > 0 else 0.0, "n": int(len(x))}


def axial_force_samples(pulls):
    """(equilibrated, at_max_force, max_force_pN): pooled element-centre axial forces, pN."""
    seen, eq, mx, fmax = set(), [], [], []
    for p in pulls:
        if p.run not in seen:
            seen.add(p.run)
            eq.append(p.measured_mean(p.reference["element_axial_force"]))
        k = int(np.argmax(p.force))
        mx.append(p.measured_mean(p.levels["element_axial_force"][k]))
        fmax.append(float(p.force[k]))
    return np.concatenate(eq), np.concatenate(mx), fmax


def axial_force_summary(pulls):
    eq, mx, fmax = axial_force_samples(pulls)
    return {"axial_force_equilibrated": distribution_stats(eq), "axial_force_max": distribution_stats(mx),
            "axial_force_max_force_pN": sorted(set(fmax))}
