"""PARDISO's fill-reducing ordering against the compressed-graph nested dissection, side by side.

    python benchmarks/bench_ordering.py [runs/paper/r000/assembled.h5] [--repeats 5]

On the tangent of an assembled network (its symmetric part, as the assembly's float32 Cholesky
sees it) times, interleaved, medians: the analysis ("pardiso":
PARDISO's METIS on the DOF graph, with ``beamfem.linsolve.pardiso._node_order`` switched off here;
"nodes": ``beamfem._ordering`` + PARDISO's symbolic phase with that order, the library's), the numeric factorization and one forward/backward solve; and the ordering's parts
(supervariables, compressed graph, METIS), and the relative residual of one unrefined float32
solve with each factor (the assembly refines it in double against the tangent).
"""
from beamfem import runtime  # first: the runtime settings precede numpy's import
runtime.configure()

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _late_network import DEFAULT, load_problem  # noqa: E402


def _t(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", nargs="?", default=str(DEFAULT))
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    net, bp = load_problem(args.checkpoint)
    from beamfem import _ordering as od
    from beamfem import linsolve as L
    from beamfem.linsolve import pardiso
    node_order = pardiso._node_order
    _, K = bp._evaluate(bp.model.state(), 0.01, True)
    S = L.make_solver("auto", symmetric="refine", single=True)._sym_fast(K)
    b = np.random.default_rng(0).standard_normal(S.shape[0])
    times = {o: {"analysis": [], "factorization": [], "solve": []} for o in ("pardiso", "nodes")}
    parts = {"supervariables": [], "graph + METIS": []}
    res = {}
    for rep in range(args.repeats + 1):  # the first round warms up (compilation), not counted
        for ordering in ("pardiso", "nodes"):
            pardiso._node_order = node_order if ordering == "nodes" else (lambda A: None)
            pardiso._ORDER_CACHE[0] = None
            p = L.PardisoSolver(mtype=2, single=True)
            ta = _t(lambda: p.analyze(S))
            tf = _t(lambda: p.factorize(S))
            x = p.solve(b)
            ts = float(np.median([_t(lambda: p.solve(b)) for _ in range(5)]))
            res[ordering] = float(np.abs(S @ x - b).max() / np.abs(b).max())
            if rep:
                for k, v in (("analysis", ta), ("factorization", tf), ("solve", ts)):
                    times[ordering][k].append(v)
            p.release()
        if rep:
            parts["supervariables"].append(_t(lambda: od.supervariables(S.indptr, S.indices)))
            parts["graph + METIS"].append(_t(lambda: od.nested_dissection(S.indptr, S.indices)) - parts["supervariables"][-1])
    gid, ng = od.supervariables(S.indptr, S.indices)
    print(f"\n{args.checkpoint}: n = {S.shape[0]}, nnz = {S.nnz}, {ng} supervariables, float32 Cholesky, "
          f"{args.repeats} interleaved repeats (medians)\n")
    print("| ordering | analysis s | factorization s | solve ms | relative residual of one solve |")
    print("|---|---|---|---|---|")
    for o, t in times.items():
        print(f"| {o} | {np.median(t['analysis']):.3f} | {np.median(t['factorization']):.3f} | "
              f"{1e3 * np.median(t['solve']):.2f} | {res[o]:.1e} |")
    print(f"\nthe ordering's parts: supervariables {1e3 * np.median(parts['supervariables']):.0f} ms, "
          f"compressed graph + METIS + expansion {1e3 * np.median(parts['graph + METIS']):.0f} ms")


if __name__ == "__main__":
    main()
