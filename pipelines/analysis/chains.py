"""Force chains (paper Fig. 6).

An element belongs to a force chain at threshold E_th when its elastic energy (axial + shear +
torsion + bending, ``element_energy`` summed over its 4 parts, aJ; the total energy of the element in
the loaded state, prestress included) exceeds E_th.  Elements are those of the pull's element
measure (``Pull.measure``, ``pipelines/analysis/measure.py``; by default the assembly's, the
paper's).  The *chain fraction* is the filament length of those elements over the total filament
length of the network.  Crosslinks are *loaded* when the
magnitude of their force resultant |(N, Q2, Q3)| exceeds 8 pN.

Power laws: f ~ F^a fitted (least squares in log-log) over the forces in ``force_range``; f ~ E^-b
over the thresholds in the tail, the decade below the largest threshold at which the fraction is
still resolved.  A fraction is resolved when it is at least the fraction of one element of one
pull (``resolution``: the median measure-element length over the network's filament length):
below it a single pull has no element left, and a mean over pulls counts elements of a few of
them only.  Fits are made per pull (as the paper reads its figure, each pull's curve) and on the
mean over the pulls; every fit records its range, its points and the fraction floor it used.
"""
import numpy as np

CHAIN_THRESHOLDS = (0.075, 0.25, 0.75)     # aJ, the 3D pictures
FRACTION_THRESHOLDS = (0.01, 0.1, 1.0)     # aJ, fraction against force
FRACTION_FORCES = (2, 20, 100)             # pN, fraction against threshold
LOADED_CROSSLINK_PN = 8.0


def element_energy(pull, level=None):
    """Total elastic energy per measure element (aJ) at level index ``level`` (None: the
    equilibrated state)."""
    e = pull.reference["element_energy"] if level is None else pull.levels["element_energy"][level]
    return pull.measured_sum(np.asarray(e, float).sum(axis=-1))


def chain_elements(pull, threshold, level):
    return element_energy(pull, level) > threshold


def chain_fraction(pull, threshold, level):
    """Length fraction of the network's filaments in elements above ``threshold`` aJ."""
    l = pull.measure_length()
    return float(l[chain_elements(pull, threshold, level)].sum() / l.sum())


def fraction_vs_force(pull, threshold):
    """(F, fraction) over all recorded levels."""
    l = pull.measure_length()
    E = pull.measured_sum(np.asarray(pull.levels["element_energy"], float).sum(axis=-1))
    return pull.force, (l[None, :] * (E > threshold)).sum(axis=1) / l.sum()


def fraction_vs_threshold(pull, force, thresholds):
    k = pull.level(force)
    if k is None:
        return None
    E = element_energy(pull, k)
    l = pull.measure_length()
    return np.array([l[E > t].sum() for t in thresholds]) / l.sum()


def chain_fraction_table(pulls, thresholds, forces):
    """{threshold: {force: mean fraction over the pulls that recorded that force}}."""
    out = {}
    for t in thresholds:
        row = {}
        for F in forces:
            v = [chain_fraction(p, t, p.level(F)) for p in pulls if p.level(F) is not None]
            if v:
                row[F] = float(np.mean(v))
        out[t] = row
    return out


def power_law_fit(x, y, lo=None, hi=None, floor=0.0):
    """Exponent a of y ~ x^a over lo <= x <= hi where y > 0 and y >= ``floor``; dict with the range
    used (None if < 2 points)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = (y > 0) & (y >= floor) & np.isfinite(y) & (x > 0)
    if lo is not None:
        ok &= x >= lo
    if hi is not None:
        ok &= x <= hi
    if ok.sum() < 2:
        return None
    a, b = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return {"exponent": float(a), "prefactor": float(np.exp(b)), "range": [float(x[ok].min()), float(x[ok].max())],
            "n_points": int(ok.sum()), "floor_fraction": float(floor)}


def threshold_grid(lo=1e-4, hi=1e2, n=61):
    return np.logspace(np.log10(lo), np.log10(hi), n)


def resolution(pull):
    """The fraction of one element of this pull: median measure-element length / total length."""
    l = pull.measure_length()
    return float(np.median(l) / l.sum())


def tail_range(thresholds, fraction, decades=1.0, floor=0.0):
    """The last ``decades`` of thresholds with a fraction > 0 and >= ``floor``."""
    f = np.asarray(fraction)
    pos = np.asarray(thresholds)[(f > 0) & (f >= floor)]
    if len(pos) == 0:
        return None, None
    return pos.max() / 10 ** decades, pos.max()


def _threshold_fit(grid, fraction, floor):
    lo, hi = tail_range(grid, fraction, floor=floor)
    return power_law_fit(grid, fraction, lo, hi, floor) if lo is not None else None


def pull_power_laws(pull, thresholds=FRACTION_THRESHOLDS, forces=FRACTION_FORCES, force_range=(20.0, 100.0),
                    grid=None):
    """The exponents of one pull's own curves, above its one-element resolution."""
    grid = threshold_grid() if grid is None else grid
    floor = resolution(pull)
    vs_thr = {}
    for F in forces:
        f = fraction_vs_threshold(pull, F, grid)
        if f is not None:
            vs_thr[F] = _threshold_fit(grid, f, floor)
    return {"vs_force": {t: power_law_fit(*fraction_vs_force(pull, t), *force_range, floor) for t in thresholds},
            "vs_threshold": vs_thr, "floor_fraction": floor}


def chain_power_laws(pulls, thresholds=FRACTION_THRESHOLDS, forces=FRACTION_FORCES, force_range=(20.0, 100.0),
                     grid=None):
    """Exponents of the pull-averaged fraction against force (per threshold) and threshold (per
    force), above the median one-element resolution of the pulls, and of every pull's own curves
    (``per_pull``, keyed "run direction")."""
    grid = threshold_grid() if grid is None else grid
    floor = float(np.median([resolution(p) for p in pulls]))
    vs_force, vs_thr = {}, {}
    for t in thresholds:
        curves = [fraction_vs_force(p, t) for p in pulls]
        Fs = np.unique(np.concatenate([c[0] for c in curves]))
        mean = np.array([np.mean([c[1][np.isclose(c[0], F)][0] for c in curves if np.isclose(c[0], F).any()])
                         for F in Fs])
        vs_force[t] = power_law_fit(Fs, mean, *force_range, floor)
    for F in forces:
        curves = [c for c in (fraction_vs_threshold(p, F, grid) for p in pulls) if c is not None]
        if curves:
            vs_thr[F] = _threshold_fit(grid, np.mean(curves, axis=0), floor)
    per_pull = {f"{p.run} {p.direction}": pull_power_laws(p, thresholds, forces, force_range, grid) for p in pulls}
    return {"vs_force": vs_force, "vs_threshold": vs_thr, "force_range_pN": list(force_range),
            "threshold_grid_aJ": [float(grid[0]), float(grid[-1]), len(grid)], "floor_fraction": floor,
            "element_measure": pulls[0].measure if pulls else None, "per_pull": per_pull}


def crosslink_force_magnitude(pull, level=None):
    f = pull.reference["crosslink_force"] if level is None else pull.levels["crosslink_force"][level]
    f = np.asarray(f, float).reshape(-1, 3)
    return np.linalg.norm(f, axis=1)


def loaded_crosslinks(pull, level, threshold=LOADED_CROSSLINK_PN):
    """Indices of crosslinks whose force magnitude exceeds ``threshold`` pN."""
    return np.nonzero(crosslink_force_magnitude(pull, level) > threshold)[0]
