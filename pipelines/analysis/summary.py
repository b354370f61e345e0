"""``analyze(DIR)``: every analysis of a campaign, ``DIR/summary.json`` and the figures.

Fixed ``summary.json`` keys (so sweeps can be compared; more are added freely): ``n_pulls``,
``n_crosslinks_mean``, ``mean_segment_length_um``, ``k_low_mean``, ``k_low_axial_mean``,
``k_low_transverse_mean``, ``k_high_mean``, ``k_high_axial_mean``, ``k_high_transverse_mean``
(pN/um), ``axial_force_equilibrated`` and ``axial_force_max`` ({mean, std, median, skewness}, pN),
``chain_fraction`` ({threshold_aJ: {force_pN: fraction}}, keys formatted with ``%g``), ``xi_um``
({force_pN: xi}, elongated scene only).  Meanings: ``docs/analysis.md``.
"""
import json
import sys
from pathlib import Path

import numpy as np

from pipelines.analysis import axial, chains, continuum, decay, figures, network_stats, stiffness
from pipelines.analysis.loading import load_campaign

CONTINUUM_FORCES = (2, 10, 20, 100)


def _key(x):
    return f"{float(x):g}"


def _plain(x):
    if isinstance(x, dict):
        return {(_key(k) if isinstance(k, (int, float, np.number)) else k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def _log(msg, quiet):
    if not quiet:
        print(msg, file=sys.stderr, flush=True)


def analyze(root, out_dir=None, figures_dir=None, render=True, decay_scene=None, nu=0.3,
            continuum_forces=CONTINUUM_FORCES, chain_thresholds=chains.CHAIN_THRESHOLDS,
            fraction_thresholds=chains.FRACTION_THRESHOLDS, fraction_forces=chains.FRACTION_FORCES,
            decay_forces=decay.DECAY_FORCES, quiet=True, measure="assembly"):
    """Analyze the campaign in ``root``; returns the summary dict (also written to ``summary.json``).

    ``decay_scene``: None = only for the elongated scene (config ``central_filament``), True/False to force.
    ``measure``: the element measure of energies, chain fractions and axial-force statistics
    (``pipelines/analysis/measure.py``: ``assembly``, the paper's elements, or ``solved``).
    """
    root = Path(root)
    out_dir = Path(out_dir) if out_dir else root
    fig_dir = Path(figures_dir) if figures_dir else out_dir / "figures"
    c = load_campaign(root, measure)
    pulls = c.pulls
    S = {"campaign": str(root), "n_pulls": len(pulls), "n_realizations": len(c.runs), "element_measure": measure,
         "directions": sorted({p.direction for p in pulls}),
         "n_axial_pulls": sum(p.axial for p in pulls), "n_transverse_pulls": sum(not p.axial for p in pulls)}
    files = []

    _log("network statistics", quiet)
    ns = network_stats.network_statistics(c.networks)
    S.update({k: v for k, v in ns.items() if k not in ("segment_lengths_um", "crosslinks_per_filament")})
    files += figures.network_statistics(ns, fig_dir)

    _log("stiffness", quiet)
    rows = stiffness.stiffness_table(pulls)
    S.update(stiffness.stiffness_summary(rows))
    S["spring_constants"] = rows
    files += figures.force_displacement(pulls, fig_dir)
    files += figures.spring_constant_histograms(rows, fig_dir)

    _log("continuum", quiet)
    comp = continuum.continuum_comparison(pulls, continuum_forces, nu)
    S["continuum_fit"] = comp["fit"]
    if comp["data"]:
        files += figures.continuum(comp, fig_dir, nu)

    _log("axial force", quiet)
    eq, mx, fmax = axial.axial_force_samples(pulls)
    S.update(axial.axial_force_summary(pulls))
    files += figures.axial_histogram(eq, mx, fmax, fig_dir)

    _log("force chains", quiet)
    levels = sorted({float(F) for p in pulls for F in p.force})
    S["chain_fraction"] = chains.chain_fraction_table(pulls, sorted(set(fraction_thresholds) | set(chain_thresholds)),
                                                      levels)
    laws = chains.chain_power_laws(pulls, fraction_thresholds, fraction_forces)
    S["chain_power_laws"] = laws
    files += figures.chain_fractions(pulls, fig_dir, fraction_thresholds, fraction_forces, laws)
    S["loaded_crosslinks"] = {"threshold_pN": chains.LOADED_CROSSLINK_PN,
                              "mean_count_at_max_force": float(np.mean(
                                  [len(chains.loaded_crosslinks(p, int(np.argmax(p.force)))) for p in pulls]))}

    do_decay = c.elongated if decay_scene is None else decay_scene
    if do_decay:
        _log("tension decay", quiet)
        dec = decay.tension_decay(pulls, decay_forces)
        S["xi_um"] = {F: (r["fit"]["xi_um"] if r["fit"] else None) for F, r in dec.items()}
        S["xi_fit"] = {F: r["fit"] for F, r in dec.items()}
        if dec:
            files += figures.tension_decay(dec, fig_dir)

    if render:
        _log("3D renders", quiet)
        from pipelines.analysis import render as rd
        S["render_offscreen"] = rd.offscreen_available()
        p0 = max(pulls, key=lambda p: (p.run == pulls[0].run, p.force.max()))
        k0 = int(np.argmax(p0.force))
        files += rd.render_chains(p0, k0, fig_dir / "3d" / f"fig6ab_chains_{p0.run}_{p0.direction}",
                                  chain_thresholds, chains.LOADED_CROSSLINK_PN, png=S["render_offscreen"])
        same = [p for p in pulls if p.run == p0.run]
        pref = [d for d in ("+t", "+n1", "+n2") if any(p.direction == d for p in same)]
        pick = [next(p for p in same if p.direction == d) for d in pref] or same[:3]
        if len(pick) < 3:
            pick = same[:3]
        files += rd.render_overlay(pick, [int(np.argmax(p.force)) for p in pick],
                                   fig_dir / "3d" / f"fig6c_overlay_{p0.run}", 0.1, png=S["render_offscreen"])
    S["figures"] = sorted(str(Path(f).relative_to(out_dir)) if Path(f).is_relative_to(out_dir) else str(f)
                          for f in files)
    S = _plain(S)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(S, indent=1))
    return S
