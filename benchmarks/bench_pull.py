"""Wall time of one paper-scale pull to 100 pN (and of the equilibration before it).

Usage::

    netforce assemble configs/paper.yaml -o runs/paper/r0          # ~30-40 min on 2 cores
    python benchmarks/bench_pull.py runs/paper/r0 --direction +t --out report.md

Equilibrates RUN_DIR (``static`` method) if ``equilibrated.h5`` is missing (its time is reported
from the file), then runs one static pull through the default 21 levels to 100 pN into a scratch
copy (the run directory's own pull files are not touched) and prints/writes a markdown report:
wall times, Newton iterations per level, force balance and energy numbers.
"""
import argparse
import json
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--direction", default="+t")
    ap.add_argument("--mode", default="static")
    ap.add_argument("--out", type=Path, default=None, help="markdown report (default: stdout only)")
    ap.add_argument("--keep", action="store_true", help="also store the pull file in RUN_DIR (if it has none)")
    ap.add_argument("--prerefine", type=int, default=0, help="pull.prerefine: halve every element N times first")
    ap.add_argument("--solver", choices=("default", "lu", "refine"), default="default",
                    help="linear solver of the pull (default: Mechanics' own; lu: PARDISO LU of the tangent; refine: "
                         "Cholesky/LDL^T of its symmetric part refined against it)")
    ap.add_argument("--newton", choices=("mixed", "ordinary"), default="mixed",
                    help="mixed-integration-point Newton (the default, beamfem.mixed) or ordinary Newton")
    ap.add_argument("--reuse-factors", choices=("on", "off"), default="off", help="pull.reuse_factors")
    ap.add_argument("--table", action="store_true",
                    help="only tabulate the finished pull files of RUN_DIR (wall times, refinement, answers)")
    args = ap.parse_args(argv)
    if args.table:
        return table(args.run_dir)

    from beamfem import runtime
    runtime.configure()  # the CLI's runtime settings (docs/runtime.md)
    from pipelines import checkpoint
    if args.solver != "default":
        import pipelines.mechanics as pm
        from beamfem import linsolve
        mode = {"lu": False, "refine": "refine"}[args.solver]
        pm.make_solver = lambda kind="auto", **kw: linsolve.make_solver(kind, symmetric=mode, check_tol=kw.get("check_tol", 1e-8))
    if args.newton == "ordinary":
        import pipelines.mechanics as pm
        init = pm.Mechanics.__init__
        pm.Mechanics.__init__ = lambda self, *a, **k: init(self, *a, **{**k, "mixed": False})
    from beamfem import linsolve as ls
    fact = {"n": 0, "s": 0.0, "cpu0": time.process_time()}
    orig_factorize = ls.CheckedSolver.factorize

    def counted(self, A, reuse=False):  # fresh factorizations only (a reuse keeps the old factors)
        t = time.perf_counter()
        n0 = (self.reuses, self.stale_failures)
        try:
            return orig_factorize(self, A, reuse=reuse)
        finally:
            if (self.reuses, self.stale_failures) == n0:
                fact["n"] += 1
                fact["s"] += time.perf_counter() - t
    ls.CheckedSolver.factorize = counted
    from pipelines.equilibrate import equilibrate
    from pipelines.inspect import summarize
    from pipelines.pull import pull

    run = args.run_dir
    eq = run / "equilibrated.h5"
    t0 = time.perf_counter()
    fresh = not checkpoint.is_complete(eq, "equilibrate")
    equilibrate(run, progress=True)
    t_eq_here = time.perf_counter() - t0
    ea, _ = checkpoint.read(eq, "equilibrate")
    net = summarize(eq, compute_residual=False)
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copy(eq, Path(tmp) / "equilibrated.h5")
        t1 = time.perf_counter()
        (p,) = pull(tmp, [args.direction], {"pull": {"mode": args.mode, "prerefine": args.prerefine,
                                                          "reuse_factors": args.reuse_factors == "on"}}, progress=True, force=True)
        t_pull = time.perf_counter() - t1
        s = summarize(p)
        attrs, g = checkpoint.read(p, "pull")
        if args.keep and not checkpoint.is_complete(run / p.name, "pull"):
            shutil.copy(p, run / (p.name + ".tmp"))
            (run / (p.name + ".tmp")).rename(run / p.name)  # atomic: never a partial pull file
    L = g["levels"]
    F = L["force_pN"]
    v = np.asarray(attrs["force_direction"])
    u = L["load_point_displacement"] @ v
    Fz = np.concatenate([[0.0], F])
    uz = np.concatenate([[0.0], u])
    work = float(np.sum(0.5 * (Fz[1:] + Fz[:-1]) * np.diff(uz)))
    rows = [f"| {f:g} | {x:.5g} | {e:.5g} | {int(it)} | {w:.1f} |"
            for f, x, e, it, w in zip(F, u, L["elastic_energy"], L["iterations"], L["wall_time_s"])]
    cmd = "python benchmarks/bench_pull.py " + " ".join(sys.argv[1:] if argv is None else argv)
    report = "\n".join([
        "# Benchmark: one paper-scale pull to 100 pN",
        "",
        f"Command: `{cmd}`",
        "",
        f"Machine: {platform.machine()}, {__import__('os').cpu_count()} cores, Python {platform.python_version()}; "
        f"date {time.strftime('%Y-%m-%d %H:%M')}.",
        "",
        f"Network (`{eq}`): {net['n_filaments']} filaments, {net['n_elements']} elements, "
        f"{net['n_crosslinks']} crosslinks, box {net['box_um']} um.",
        "",
        "| quantity | value |",
        "|---|---|",
        f"| equilibration (`{ea['method']}`) wall time | {float(ea['wall_time_s']):.1f} s "
        f"({int(ea['iterations'])} Newton iterations, {int(ea['steps'])} pseudo-time steps){'' if fresh else ' (from the file)'} |",
        f"| equilibrated residual (2-norm) | {float(ea['residual_norm']):.3e} pN |",
        f"| pull {args.direction} ({args.mode}) wall time, 21 levels to 100 pN | {t_pull:.1f} s |",
        f"| Newton iterations (total, final discretization) | {int(L['iterations'].sum())} |",
        f"| fresh factorizations (all attempts) / their wall time | {fact['n']} / {fact['s']:.1f} s |",
        f"| CPU time of the process | {time.process_time() - fact['cpu0']:.1f} s |",
        f"| elements halved before the pull (prerefine) | {int(attrs['prerefine'])} time(s): "
        f"{len(g['filaments']['element_nodes'])} elements |",
        f"| refinement rounds / refined filaments | {int(attrs['refinement_rounds'])} / "
        f"{list(np.asarray(attrs['refined_filaments']).tolist())} |",
        f"| wall time of the final attempt | {float(attrs['wall_time_s']):.1f} s |",
        f"| solved cluster | {int(attrs['n_cluster_filaments'])} filaments, {int(attrs['n_pinned_nodes'])} pinned nodes |",
        f"| force balance max |sum R + F|/F | {s['force_balance']:.2e} |",
        f"| work (trapezoid, 21 levels) vs stored energy at 100 pN | {work:.5g} vs {float(L['elastic_energy'][-1]):.5g} aJ |",
        "",
        "| F (pN) | u.f (um) | dE (aJ) | Newton its | wall (s) |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ])
    print(report)
    if args.out:
        args.out.write_text(report)
    print(json.dumps({"pull_wall_s": t_pull, "equilibrate_wall_s": float(ea["wall_time_s"]),
                      "this_call_s": t_eq_here}), file=sys.stderr)


def table(run):
    """Markdown table of every complete ``pull_*.h5`` in ``run``."""
    import h5py
    from pipelines import checkpoint
    print("| direction | elements | prerefine / refinement rounds (filaments) | wall s, total (final attempt) | "
          "Newton its (attempted) | u.f at 0.5 pN, um | u.f at 100 pN, um | max \\|sum R + F\\| / F |")
    print("|---|---|---|---|---|---|---|---|")
    for path in sorted(run.glob("pull_*.h5")):
        if not checkpoint.is_complete(path, "pull"):
            continue
        with h5py.File(path, "r") as f:
            a, L = f.attrs, f["levels"]
            F, v = L["force_pN"][()], np.asarray(a["force_direction"])
            u = L["load_point_displacement"][()] @ v
            bal = np.linalg.norm(L["reaction_sum"][()] + F[:, None] * v[None], axis=1) / F
            att = int(L["iterations_attempted"][()].sum()) if "iterations_attempted" in L else None
            print(f"| {a['direction']} | {f['filaments/element_nodes'].shape[0]} | {int(a.get('prerefine', 0))} / "
                  f"{int(a['refinement_rounds'])} ({len(a['refined_filaments'])}) | "
                  f"{float(a['wall_time_total_s']):.0f} ({float(a['wall_time_s']):.0f}) | "
                  f"{int(L['iterations'][()].sum())} ({att if att is not None else '-'}) | {u[0]:.4f} | "
                  f"{u[-1]:.4f} | {bal.max():.1e} |")


if __name__ == "__main__":
    main()
