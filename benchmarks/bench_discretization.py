"""Discretization: run time against error, every scheme against uniform refinement 3.

    python benchmarks/bench_discretization.py UNIFORM_DIR [LOCAL_DIR ...] [--reference 'equilibrate.refine=3']

UNIFORM_DIR: the sweep folder of ``benchmarks/scenes/mid_refine.yaml`` (points
``equilibrate.refine=n``, n = 0..3); LOCAL_DIR: sweep or campaign folders of other schemes on the
same networks (``benchmarks/scenes/mid_local.yaml``: points ``pull.refine_near=...``;
``mid_previous.yaml``: a campaign, named by its folder).  Every point is read with
the analysis' own functions (element measure: the assembly's elements) and compared pull by pull
(same realization and direction) with the reference point:

* ``u.f``: the load point's displacement along the force at every level the two pulls share, the
  largest relative error of the pull; max and median over pulls;
* ``W100``: the stored energy change at 100 pN (``levels/elastic_energy``), relative error; max
  over pulls;
* ``k_low``, ``k_high`` (per pull, max relative error), ``E_eff`` (the pooled continuum fit), the
  axial-force statistics at the largest force (mean, std and median: the largest difference in
  units of the reference's std, since the median and mean are near zero; the skewness: relative)
  and the chain fractions (thresholds 0.01, 0.1, 1 aJ at 2, 20, 100 pN: the largest relative
  error of those of the nine, pull-averaged, that the reference resolves, i.e. at least one
  element per pull), each against the reference's value;
* time per network: the equilibration's wall time plus the six pulls' (``wall_time_s`` of the
  equilibrated file, ``wall_time_total_s`` of the pull files: the campaign ran one task at a time,
  ``-j 1``), median over networks, and the solved elements.

A scheme whose pulls refine at setup (``pull.refine_near``) spends the refinement and its
re-equilibration before the first pull's clock starts (``RUN/refined_near.h5``, loaded by the
others): ``--setup`` times one such setup per network (``locally_refined_setup``, one thread) and
adds it once.  Pull files that record ``cpu_time_total_s`` also give the median and largest pull
CPU seconds.
"""
import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

THRESHOLDS, FORCES = (0.01, 0.1, 1.0), (2.0, 20.0, 100.0)


def points(campaign_dir):
    """{name: folder}: the points of a sweep folder, or the campaign folder itself (its name)."""
    root = Path(campaign_dir)
    if not (root / "points").is_dir():
        return {root.name: root}
    return {d.name: d for d in sorted((root / "points").iterdir()) if d.is_dir()}


def rel(a, b):
    return abs(a - b) / abs(b) if b else (0.0 if a == b else np.inf)


def per_pull(p, q):
    """Errors of pull p against reference pull q."""
    from pipelines.analysis.stiffness import spring_constants, work_conjugate_displacement
    Fp, dp = work_conjugate_displacement(p)
    Fq, dq = work_conjugate_displacement(q)
    common = [F for F in Fp if np.isclose(Fq, F).any()]
    uf = max(rel(dp[np.isclose(Fp, F)][0], dq[np.isclose(Fq, F)][0]) for F in common)
    kp, kq = spring_constants(p), spring_constants(q)
    W = [float(np.asarray(x.levels["elastic_energy"])[x.level(100.0)]) if x.level(100.0) is not None else np.nan
         for x in (p, q)]
    return {"uf": uf, "W100": rel(*W), "k_low": rel(kp["k_low"], kq["k_low"]),
            "k_high": rel(kp["k_high"], kq["k_high"]), "same_load_filament": p.load_filament == q.load_filament}


def pooled(pulls):
    from pipelines.analysis import axial, chains, continuum
    ax = axial.axial_force_summary(pulls)["axial_force_max"]
    cf = chains.chain_fraction_table(pulls, THRESHOLDS, FORCES)
    return {"E_eff": continuum.continuum_comparison(pulls)["fit"].get("E_eff_Pa"),
            "axial": {k: ax[k] for k in ("mean", "std", "median", "skewness")},
            "chains": {(t, F): cf[t].get(F) for t in THRESHOLDS for F in FORCES},
            "resolution": float(np.median([chains.resolution(p) for p in pulls]))}


def network_times(point_dir, pulls):
    import h5py
    out = {}
    for run in sorted({p.run for p in pulls}):
        with h5py.File(Path(point_dir) / run / "equilibrated.h5", "r") as f:
            t_eq = float(f.attrs["wall_time_s"])
        t_pulls = sum(float(p.attrs["wall_time_total_s"]) for p in pulls if p.run == run)
        ne = max(len(p.element_length()) for p in pulls if p.run == run)
        out[run] = (t_eq, t_pulls, ne)
    return out


def setup_time(point_dir, run, radii):
    """CPU seconds of one pull setup with its local refinement (``radii``, um), one thread."""
    from beamfem import runtime
    from pipelines import pull_refine as PR
    from pipelines import pull_setup as PS
    from pipelines.equilibrate import load_network
    runtime.configure()
    net, _, _ = load_network(Path(point_dir) / run / "equilibrated.h5", "equilibrate")
    c0 = time.process_time()
    PR.locally_refined_setup(PS.PullSetup(net), list(radii))
    return time.process_time() - c0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("uniform", type=Path)
    ap.add_argument("local", type=Path, nargs="*")
    ap.add_argument("--reference", default="equilibrate.refine=3")
    ap.add_argument("--setup", action="store_true", help="time the pulls' local-refinement setup (see above)")
    a = ap.parse_args(argv)

    from pipelines.analysis.loading import load_campaign
    pts = points(a.uniform)
    for d in a.local:
        pts.update(points(d))
    camp = {name: load_campaign(d).pulls for name, d in pts.items()}
    ref = {(p.run, p.direction): p for p in camp[a.reference]}
    ref_pooled = pooled(camp[a.reference])
    print(f"reference {a.reference}: {len(ref)} pulls; machine: {os.popen('lscpu').read().split('Model name:')[1].split(chr(10))[0].strip()}")
    head = (f"{'scheme':34s} {'pulls':>5s} {'elements':>8s} {'t/net s':>8s} {'u.f max':>8s} {'u.f med':>8s} "
            f"{'W100':>7s} {'k_low':>7s} {'k_high':>7s} {'E_eff':>7s} {'N/std':>7s} {'skew':>7s} {'chains':>7s}")
    print(head)
    for name, pulls in camp.items():
        pairs = [(p, ref[(p.run, p.direction)]) for p in pulls if (p.run, p.direction) in ref]
        errs = [per_pull(p, q) for p, q in pairs]
        po = pooled([p for p, _ in pairs])
        rq = pooled([q for _, q in pairs]) if len(pairs) < len(ref) else ref_pooled
        ax = max(abs(po["axial"][k] - rq["axial"][k]) / rq["axial"]["std"] for k in ("mean", "std", "median"))
        skew = rel(po["axial"]["skewness"], rq["axial"]["skewness"])
        # a fraction below one element per pull (the reference's, ``chains.resolution``) is a count
        # of single elements in a few pulls, not a resolved quantity: left out
        counted = [k for k in po["chains"] if po["chains"][k] is not None and rq["chains"][k]
                   and rq["chains"][k] >= rq["resolution"]]
        ch = max(rel(po["chains"][k], rq["chains"][k]) for k in counted)
        times = network_times(pts[name], pulls)
        radii = [float(x) for x in np.atleast_1d(pulls[0].attrs.get("refine_near_um", []))]
        extra = {run: setup_time(pts[name], run, radii) for run in times} if a.setup and radii else {}
        cpu = [float(p.attrs["cpu_time_total_s"]) for p in pulls if "cpu_time_total_s" in p.attrs]
        t_net = np.median([t_eq + t_p + extra.get(run, 0.0) for run, (t_eq, t_p, _) in times.items()])
        ne = int(np.median([v[2] for v in times.values()]))
        col = lambda k: max(e[k] for e in errs)
        print(f"{name:34s} {len(pairs):5d} {ne:8d} {t_net:8.1f} {100 * col('uf'):7.2f}% "
              f"{100 * np.median([e['uf'] for e in errs]):7.2f}% {100 * col('W100'):6.2f}% {100 * col('k_low'):6.2f}% "
              f"{100 * col('k_high'):6.2f}% {100 * rel(po['E_eff'], rq['E_eff']):6.2f}% {100 * ax:6.2f}% {100 * skew:6.2f}% "
              f"{100 * ch:6.2f}%" + (f"  pull CPU s median {np.median(cpu):.1f}, max {max(cpu):.1f}" if cpu else "") + ("" if all(e["same_load_filament"] for e in errs) else "  (load filament differs)"))
        if extra:
            print(f"{'':34s} (setups: {', '.join(f'{r} {v:.1f} CPU-s' for r, v in extra.items())}, included once)")
    print("errors: relative to the reference, max over pulls (u.f: over levels too; med: median over pulls); "
          "N/std: worst of mean/std/median of the axial force at the largest force over the reference's std; "
          "chains: worst of the 9 fractions resolved in the reference (at least one element per pull: "
          f"{', '.join(f'{t:g} aJ at {F:g} pN' for t, F in counted)})")


if __name__ == "__main__":
    main()
