"""Work-precision of the HSR beam element: error against CPU time, side by side with OpenSees.

    python benchmarks/bench_beam.py [--repeats 5] [--no-opensees] [--no-cold] [--goal-only]

Cases
-----
1. Large-deflection cantilever (L = 1, EI = 1, EA = 1e8, GA = E/2.6), dead tip load P L^2/EI = 1
   and 10, 10 equal load steps: relative tip error |tip - exact| / |exact tip displacement|
   against the extensible, shearable elastica (``beamfem.exact``, solve_bvp to 1e-10).
   OpenSees: 3D elasticBeamColumn with the Corotational transformation, same steps
   (``benchmarks/opensees_cantilever.py``).  Ours with the settings of `netforce beam` (Newton with
   position/tangent sweeps, ``pipelines.beam_problem.RT_SWEEPS``, ``RT_FRESH_FIRST``), through ``solve_static``'s default
   path (compiled dense Newton below 600 DOFs); also the same solve on the Python path
   (``compiled=False``) and the plain-Newton iteration count (``rt_sweeps`` = 0).
   Iterations count Newton updates; with ``rt_fresh_first`` each load step costs one tangent more.
2. F-actin slenderness (L = 4 um, E = 1e9, nu = 0.3, A = 1.9e-7, I = 2.85e-11): transverse point load
   1e-5 pN at s = 1.3 um, 1 step: error of the load-point deflection against Timoshenko's linear
   closed form (Euler-Bernoulli plus the P a / GA shear term, which is 6e-5 of it here).
3. numba: cold start (empty kernel cache, in a subprocess) and warm start of
   `netforce beam configs/beam/elastica_cantilever.yaml` (wall and CPU seconds of the subprocess).

Times are CPU seconds (``time.process_time``) of model build + solve, medians over repeats, in one
run, after a warm-up solve (compiled kernels cached on disk); the cantilever's repeats interleave
ours (compiled), ours (Python path) and OpenSees, so that their ratios compare the same moments.
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from beamfem import runtime  # noqa: E402  (the CLI's runtime settings: docs/runtime.md)

runtime.configure()

from beamfem import exact  # noqa: E402
from beamfem import post  # noqa: E402
from beamfem.loads import PointLoad, support_mask  # noqa: E402
from beamfem.model import BeamModel, Stiffness  # noqa: E402
from beamfem.newton import NewtonSettings  # noqa: E402
from beamfem.static import StaticProblem, solve_static  # noqa: E402
from pipelines.beam_problem import RT_FRESH_FIRST, RT_SWEEPS  # noqa: E402

E, G = 1e8, 1e8 / 2.6
CANTILEVER = Stiffness.from_material(E=E, G=G, A=1.0, I2=1e-8, I3=1e-8, Ip=2e-8)
ACTIN = Stiffness.from_material(E=1e9, G=1e9 / 2.6, A=1.9e-7, I2=2.85e-11, I3=2.85e-11, Ip=5.7e-11)
NS = (1, 2, 3, 4, 5, 6, 8, 16, 32, 64)


def solve_cantilever(n, load, steps=10, compiled="auto", sweeps=RT_SWEEPS):
    """Tip (x, y), Newton iterations, CPU seconds of build + solve."""
    t0 = time.process_time()
    m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [1.0, 0, 0]])], n, CANTILEVER)
    p = StaticProblem(m, [PointLoad.at(m, 0, 1.0, force=[0, load, 0])],
                      support_mask(m, [(0, 0.0, "clamped")]),
                      settings=NewtonSettings(rt_sweeps=sweeps, rt_fresh_first=RT_FRESH_FIRST))
    res = solve_static(p, steps, compiled=compiled)
    tip = post.point_values(m, m.filaments[0].elements[-1], 1.0)["position"]
    return tip[:2], sum(r["iterations"] for r in res), time.process_time() - t0


def solve_actin_interior(n, a=1.3, load=1e-5):
    t0 = time.process_time()
    m = BeamModel.from_polylines([np.array([[0.0, 0, 0], [4.0, 0, 0]])], n, ACTIN)
    p = StaticProblem(m, [PointLoad.at(m, 0, a, force=[0, load, 0])],
                      support_mask(m, [(0, 0.0, "clamped")]),
                      settings=NewtonSettings(rt_sweeps=RT_SWEEPS, rt_fresh_first=RT_FRESH_FIRST))
    res = solve_static(p, 1)
    e, xi = m.locate(0, a)
    v = post.point_values(m, e, xi)["displacement"][1]
    return v, sum(r["iterations"] for r in res), time.process_time() - t0


def median_run(fn, repeats, *args, **kw):
    fn(*args, **kw)  # warm-up (kernels, imports)
    runs = [fn(*args, **kw) for _ in range(repeats)]
    return runs[0][0], runs[0][1], statistics.median(r[2] for r in runs)


def cantilever_table(repeats, with_opensees):
    rows = []
    osp = None
    if with_opensees:
        try:
            sys.path.insert(0, str(ROOT / "benchmarks"))
            import opensees_cantilever as osp  # noqa: F811
        except Exception as err:  # openseespy missing or its BLAS not installed
            print(f"(OpenSees not run: {err})")
    for load in (1.0, 10.0):
        ref = exact.cantilever_tip_load(load, 1.0, 1.0, EA=E, GA=G)
        scale = np.linalg.norm(ref.tip_displacement)
        for n in NS:
            # interleaved repeats (ours, Python path, OpenSees, ours, ...): the machine's load
            # drifts, and the ratios should compare runs made at the same moment
            fns = {"ours": lambda: solve_cantilever(n, load),
                   "py": lambda: solve_cantilever(n, load, compiled=False)}
            if osp is not None:
                fns["os"] = lambda: osp.solve(n, load)
            for f in fns.values():
                f()  # warm-up (kernels, imports)
            runs = {k: [] for k in fns}
            for _ in range(repeats):
                for k, f in fns.items():
                    runs[k].append(f())
            (tip, its, _), (tip_py, its_py, _) = runs["ours"][0], runs["py"][0]
            ms = {k: 1e3 * statistics.median(r[2] for r in runs[k]) for k in ("ours", "py")}
            # same answer; the iteration count may differ by one where round-off (1e-16) flips a
            # convergence test at the residual's round-off floor (seen at n = 32)
            assert abs(its_py - its) <= 1 and np.allclose(tip_py, tip, rtol=0, atol=1e-10), (n, load)
            _, its0, _ = solve_cantilever(n, load, sweeps=0)
            row = {"load": load, "n": n, "err": np.linalg.norm(np.array(tip) - ref.tip) / scale,
                   "iters": its, "ms": ms["ours"], "py_ms": ms["py"], "iters0": its0,
                   "iters_py": its_py}
            if osp is not None:
                o = runs["os"]
                row.update(os_err=np.linalg.norm(np.array(o[0]["tip"]) - ref.tip) / scale,
                           os_iters=o[0].get("iterations"), os_ms=1e3 * statistics.median(r["seconds"] for r in o))
            rows.append(row)
    return rows


def goal_table(osp, repeats):
    """The issue-2 goal measured head to head: OpenSees with 16 elements against ours with the
    fewest elements that reach its error, repeats interleaved (ours, OpenSees, ours, ...).
    Returns rows {load, os_err, n, err, ms, os_ms, ratio (of medians), paired (median of the
    per-repeat ratios)}."""
    out = []
    for load in (1.0, 10.0):
        ref = exact.cantilever_tip_load(load, 1.0, 1.0, EA=E, GA=G)
        scale = np.linalg.norm(ref.tip_displacement)
        err = lambda tip: float(np.linalg.norm(np.array(tip) - ref.tip) / scale)  # noqa: E731
        os_err = err(osp.solve(16, load)["tip"])
        n = next(k for k in range(1, 17) if err(solve_cantilever(k, load)[0]) <= os_err)
        ours, theirs = [], []
        for _ in range(repeats):
            ours.append(solve_cantilever(n, load)[2])
            theirs.append(osp.solve(16, load)["seconds"])
        out.append({"load": load, "os_err": os_err, "n": n, "err": err(solve_cantilever(n, load)[0]),
                    "ms": 1e3 * statistics.median(ours), "os_ms": 1e3 * statistics.median(theirs),
                    "ratio": statistics.median(theirs) / statistics.median(ours),
                    "paired": statistics.median(t / o for t, o in zip(theirs, ours))})
    return out


def print_goal(osp, repeats):
    print("\nIssue-2 goal, head to head (OpenSees n = 16 vs ours with the fewest elements reaching its error;"
          f" {repeats} interleaved repeats)\n")
    print("| PL^2/EI | OpenSees n = 16 error | CPU ms | ours n | error | CPU ms | OpenSees / ours (medians) |"
          " median of paired ratios |")
    print("|---|---|---|---|---|---|---|---|")
    for r in goal_table(osp, repeats):
        print(f"| {r['load']:g} | {r['os_err']:.2e} | {r['os_ms']:.1f} | {r['n']} | {r['err']:.2e} | {r['ms']:.2f} |"
              f" {r['ratio']:.1f} | {r['paired']:.1f} |")


def actin_table(repeats):
    a, P = 1.3, 1e-5
    ei, ga = ACTIN.EI2, ACTIN.GA2
    v_ref = exact.timoshenko_cantilever(4.0, ei, ga, a, P, a)[0]
    rows = []
    for n in (1, 2, 4, 8, 16):
        v, its, sec = median_run(solve_actin_interior, repeats, n, a, P)
        rows.append({"n": n, "err": abs(v - v_ref) / abs(v_ref), "iters": its, "ms": 1e3 * sec})
    return rows


CLI_CONFIG = "configs/beam/elastica_cantilever.yaml"


def cold_warm(warm_repeats=3):
    """{cold, warm}: (wall s, CPU s) of `netforce beam CLI_CONFIG` in a subprocess; cold with an
    empty NUMBA_CACHE_DIR (every kernel compiled), warm = median of the later runs on that cache."""
    import resource
    out = {"warm": []}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for i in range(1 + warm_repeats):
            c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "cli.main", "beam", CLI_CONFIG, "--quiet"], cwd=ROOT, env=env,
                           check=True, stdout=subprocess.DEVNULL)
            c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            run = (time.perf_counter() - t0, (c1.ru_utime + c1.ru_stime) - (c0.ru_utime + c0.ru_stime))
            if i == 0:
                out["cold"] = run
            else:
                out["warm"].append(run)
    out["warm"] = tuple(statistics.median(r[k] for r in out["warm"]) for k in (0, 1))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-opensees", action="store_true")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold/warm CLI start measurement")
    ap.add_argument("--goal-only", action="store_true", help="only the head-to-head issue-2 goal table")
    args = ap.parse_args()
    if args.goal_only:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        import opensees_cantilever as osp
        solve_cantilever(3, 1.0)  # warm-up
        osp.solve(16, 1.0)
        print_goal(osp, 5 * args.repeats)
        return
    rows = cantilever_table(args.repeats, not args.no_opensees)
    print("\n### Cantilever, dead tip load, 10 equal load steps (CPU ms, median of %d)\n" % args.repeats)
    has_os = "os_err" in rows[0]
    head = ("| PL^2/EI | n | netforce HSR error | its (plain Newton) | CPU ms compiled | CPU ms Python path |")
    head += " OpenSees corot. error | its | CPU ms |" if has_os else ""
    print(head)
    print("|" + "---|" * (9 if has_os else 6))
    for r in rows:
        py_its = "" if r["iters_py"] == r["iters"] else f" ({r['iters_py']} its)"
        line = (f"| {r['load']:g} | {r['n']} | {r['err']:.2e} | {r['iters']} ({r['iters0']}) | {r['ms']:.2f} |"
                f" {r['py_ms']:.1f}{py_its} |")
        if has_os:
            line += f" {r['os_err']:.2e} | {r['os_iters']} | {r['os_ms']:.1f} |"
        print(line)
    if has_os:
        print("\nIssue-2 goal: OpenSees's 16-element error at a fifth of its time or less (ratios of rows"
              " measured at different moments; see the head-to-head table below)\n")
        print("| PL^2/EI | OpenSees n = 16: error, CPU ms | ours: smallest n with error <= it | error | CPU ms |"
              " OpenSees time / ours |")
        print("|---|---|---|---|---|---|")
        for load in (1.0, 10.0):
            o = next(r for r in rows if r["load"] == load and r["n"] == 16)
            w = next(r for r in rows if r["load"] == load and r["err"] <= o["os_err"])
            print(f"| {load:g} | {o['os_err']:.2e}, {o['os_ms']:.1f} | {w['n']} | {w['err']:.2e} | {w['ms']:.2f} |"
                  f" {o['os_ms'] / w['ms']:.1f} |")
    if has_os:
        import opensees_cantilever as osp
        print_goal(osp, 5 * args.repeats)
    print("\n### F-actin cantilever (L = 4 um), interior point load at s = 1.3 um, linear regime\n")
    print("| n | error of load-point deflection vs Timoshenko | iterations | CPU ms |")
    print("|---|---|---|---|")
    for r in actin_table(args.repeats):
        print(f"| {r['n']} | {r['err']:.2e} | {r['iters']} | {r['ms']:.1f} |")
    if args.no_cold:
        return
    cw = cold_warm()
    print(f"\n### numba compile cost: `netforce beam {CLI_CONFIG}`\n")
    print(f"cold start (empty NUMBA_CACHE_DIR): {cw['cold'][0]:.1f} s wall, {cw['cold'][1]:.1f} s CPU; "
          f"warm (cached kernels, median of 3): {cw['warm'][0]:.2f} s wall, {cw['warm'][1]:.2f} s CPU")


if __name__ == "__main__":
    main()
