"""Sparse linear solvers on the stand-in network tangent, side by side in one run.

    python benchmarks/bench_linear_solvers.py [--repeats 5] [--out report.md]

For each variant of the stand-in (SPD; indefinite with 5 negative eigenvalues;
indefinite plus a 1e-6 relative antisymmetric part, as past buckling) and each
installed backend of ``beamfem.linsolve`` (raw, without the residual check):
analysis time (where the backend exposes it separately), first factorization
(analysis + numeric), repeated numeric factorization with the same pattern
(values scaled), solve time and relative residual; medians over ``repeats``.
Then the checked solvers of ``make_solver`` (auto chains and the robust
fallback) with the backend that served and what the fallback cost.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)
from beamfem import runtime  # noqa: E402  (the CLI's runtime settings: docs/runtime.md)

runtime.configure()

from standin_network import standin_network  # noqa: E402

from beamfem import linsolve as L  # noqa: E402
from beamfem.linsolve._base import _sym_part  # noqa: E402


def _t(f, *a):
    t = time.perf_counter()
    out = f(*a)
    return time.perf_counter() - t, out


def bench_backend(kind, A, b, repeats):
    """Medians of (analysis, first, repeat numeric, solve) and the worst residual; or the error."""
    ana, first, rep, sol, res = [], [], [], [], []
    A2 = A * 1.01
    for _ in range(repeats):
        s = L.BACKENDS[kind]()
        M, M2 = (_sym_part(A), _sym_part(A2)) if s.symmetric else (A, A2)
        if hasattr(s, "analyze"):
            ta, _ = _t(s.analyze, M)
            ana.append(ta)
            s = L.BACKENDS[kind]()
        try:
            tf, _ = _t(s.factorize, M)
            first.append(tf)
            tr, _ = _t(s.factorize, M2)
            rep.append(tr)
            ts, x = _t(s.solve, b)
        except (ArithmeticError, RuntimeError, np.linalg.LinAlgError) as exc:
            return dict(error=str(exc).splitlines()[0][:70])
        sol.append(ts)
        res.append(np.linalg.norm(M2 @ x - b) / np.linalg.norm(b))
    med = statistics.median
    return dict(analysis=med(ana) if ana else None, first=med(first), repeat=med(rep), solve=med(sol),
                residual=max(res))


def bench_checked(kind, symmetric, A, b, repeats):
    """make_solver(kind, symmetric): factorize + solve (fallback included), twice per repeat."""
    first, rep, served, fb = [], [], None, 0
    for _ in range(repeats):
        s = L.make_solver(kind, symmetric=symmetric)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", L.LinearSolverFallback)
            t = time.perf_counter()
            s.factorize(A)
            x = s.solve(b)
            first.append(time.perf_counter() - t)
            t = time.perf_counter()
            s.factorize(A * 1.01)
            x = s.solve(b)
            rep.append(time.perf_counter() - t)
        served, fb, res = s.name, s.fallbacks, s.last_residual
    return dict(first=statistics.median(first), repeat=statistics.median(rep), served=served,
                fallbacks=fb, residual=res, chain=" > ".join(s.chain))


def fmt(v):
    return "—" if v is None else f"{v:.3f}"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=None, help="also write the markdown here")
    ap.add_argument("--backends", default=None, help="comma-separated subset")
    args = ap.parse_args(argv)
    # "dense" (LAPACK LU of the densified matrix, for n < 600 only) would need 18 GB here
    avail = [k for k in L.available_backends() if k != "dense"]
    if args.backends:
        avail = [k for k in args.backends.split(",") if k in avail]
    variants = [
        ("SPD", dict()),
        ("indefinite (5 negative eigenvalues)", dict(n_negative=5)),
        ("indefinite + 1e-6 antisymmetric", dict(n_negative=5, asym=1e-6)),
    ]
    rng = np.random.default_rng(1)
    lines = []

    def out(s=""):
        print(s, flush=True)
        lines.append(s)

    cmd = "python benchmarks/bench_linear_solvers.py" + (f" --repeats {args.repeats}" if args.repeats != 5 else "")
    out(f"Command: `{cmd}`  ")
    out(f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared with other jobs), Python "
        f"{platform.python_version()}, numpy {np.__version__}; times in seconds, medians over "
        f"{args.repeats} repeats; residual = max ||A x - b||/||b|| (symmetric backends: against (A+A^T)/2).")
    for vname, kw in variants:
        t, (A, info) = _t(lambda: standin_network(return_info=True, **kw))
        b = rng.standard_normal(A.shape[0])
        out()
        out(f"### {vname}: n = {info['n']}, nnz = {info['nnz']}, link radius {info['link_radius']} um, "
            f"{info['components']} components (largest {info['largest_component']} of 834 filaments)"
            + (f", shift sigma = {info['sigma']:.3e}" if info["sigma"] else ""))
        out()
        out("| backend | analysis | first factorization | repeated numeric (same pattern) | solve | residual |")
        out("| --- | --- | --- | --- | --- | --- |")
        for k in avail:
            r = bench_backend(k, A, b, args.repeats)
            if "error" in r:
                out(f"| {k} | | fails: {r['error']} | | | |")
            else:
                out(f"| {k} | {fmt(r['analysis'])} | {fmt(r['first'])} | {fmt(r['repeat'])} | "
                    f"{fmt(r['solve'])} | {r['residual']:.1e} |")
        out()
        out("| make_solver | chain | served | fallbacks (per 2 solves) | first factorize+solve | repeated "
            "| backward error (its check) |")
        out("| --- | --- | --- | --- | --- | --- | --- |")
        for kind, sym in [("auto", False), ("auto", "refine"), ("superlu_sym", False)]:
            if kind != "auto" and kind not in avail:
                continue
            r = bench_checked(kind, sym, A, b, args.repeats)
            out(f"| `{kind}`, symmetric={sym} | {r['chain']} | {r['served']} | {r['fallbacks']} | "
                f"{fmt(r['first'])} | {fmt(r['repeat'])} | {r['residual']:.1e} |")
    if args.out:
        with open(args.out, "w") as f:
            f.write("# Sparse linear solvers on the stand-in network tangent\n\n")
            f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
