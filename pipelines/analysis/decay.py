"""Tension decay along the loaded filament (paper Fig. 7, elongated scene: the central filament).

N(d): the axial force at the centres of the loaded filament's elements against their distance
d = |s_centre - s_load| (um, along the filament's reference arc length) from the load point, at each
force; mean and standard deviation over the pulls (ddof 0).  The decay length xi comes from a
least-squares line through ln <N>(d): ln <N> = ln N0 - d / xi, fitted over 0 <= d <= d_end where
d_end is the last distance before <N> first falls below ``floor * F`` (default 0.02 F) or the
far end of the filament.  The fit range is reported with every xi.
"""
import numpy as np

DECAY_FORCES = (2, 10, 20, 50, 100)


def filament_elements(pull, filament):
    """Element ids of ``filament`` in arc-length order and their centre arc lengths (um)."""
    ef = pull.element_filament()
    els = np.nonzero(ef == filament)[0]
    l = pull.element_length()[els]
    s = np.concatenate([[0.0], np.cumsum(l)[:-1]]) + 0.5 * l
    return els, s


def tension_profile(pull, force):
    """(d, N): distance from the load point (um, ascending) and axial force (pN) on the loaded filament."""
    k = pull.level(force)
    if k is None:
        return None
    els, s = filament_elements(pull, pull.load_filament)
    d = np.abs(s - pull.load_s)
    o = np.argsort(d, kind="stable")
    return d[o], np.asarray(pull.levels["element_axial_force"][k], float)[els][o]


def fit_decay(d, N, force, floor=0.02):
    """Exponential fit of the mean profile; dict with xi_um, N0_pN and the fit range (None if < 2 points)."""
    d, N = np.asarray(d, float), np.asarray(N, float)
    below = np.nonzero(N < floor * force)[0]
    end = below[0] if len(below) else len(N)
    if end < 2:
        return None
    slope, icpt = np.polyfit(d[:end], np.log(N[:end]), 1)
    if slope >= 0:
        return None
    return {"xi_um": float(-1.0 / slope), "N0_pN": float(np.exp(icpt)),
            "fit_range_um": [float(d[0]), float(d[end - 1])], "n_points": int(end), "floor_fraction": floor}


def tension_decay(pulls, forces=DECAY_FORCES, floor=0.02):
    """{force: {d, mean, std, curves, fit}} over the pulls (one campaign of one scene), on the
    element-centre distances of the first pull (others linearly interpolated onto them where
    their loaded filament's elements differ)."""
    out = {}
    for F in forces:
        prof = [q for q in (tension_profile(p, F) for p in pulls) if q is not None]
        if not prof:
            continue
        d = prof[0][0]
        d = d[d <= min(q[0][-1] for q in prof) * (1 + 1e-12)]
        # pulls whose loaded filament was discretized differently (an adaptive refinement) are
        # interpolated onto the first pull's element centres
        curves = np.array([q[1][:len(d)] if len(q[0]) >= len(d) and np.allclose(q[0][:len(d)], d, rtol=0, atol=1e-9)
                           else np.interp(d, q[0], q[1]) for q in prof])
        mean, std = curves.mean(axis=0), curves.std(axis=0)
        out[F] = {"d": d, "mean": mean, "std": std, "curves": curves, "fit": fit_decay(d, mean, F, floor)}
    return out
