"""A pull's Newton matrix factored with its fixed rows kept (identity rows, stored zeros) and with
the free DOFs alone (``beamfem.assembly.FreeDofs``), side by side.

    python benchmarks/bench_free_dofs.py RUN [RUN ...] [--direction +t] [--repeats 7]

For each run directory (``equilibrated.h5``; with the paper scene's ``refine_near`` [2.0], its
``refined_near.h5`` used when present): the static pull's first Newton matrix at the equilibrium
(K + C/h, the pinned shell and the held and pruned parts fixed; right-hand side the
residual of the first level, 0.5 pN along ``--direction``), factored by the pull's solver
(float32 Cholesky of the symmetric part through PARDISO, refined in double), once with the
Dirichlet rows of ``apply_dirichlet_scaled`` and once reduced to the free DOFs.  Printed: the
sizes, PARDISO's factorization MFlop of each pattern (its own estimate after the analysis), the
median CPU seconds of ``--repeats`` factorizations and refined solves, alternating between the
two, the refined solution's relative residual (inf-norms; the refinement stops at 1e-4) and the
largest difference of the two solutions (relative to the largest entry).  One thread.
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


def pardiso_mflop(A):
    """PARDISO's factorization MFlop estimate for A's pattern, in the order the pull's solver uses."""
    from beamfem import _ordering
    from beamfem.linsolve.pardiso import PardisoSolver
    ps = PardisoSolver(mtype=2, single=True)
    _, M = ps._setup(A)
    ps._ps.perm = _ordering.nested_dissection(A.indptr, A.indices)
    ps._ps.set_iparm(5, 1)
    ps._ps.set_iparm(19, -1)  # compute the flop count in the analysis
    ps._call(11, M, np.zeros((A.shape[0], 1)))
    return int(ps._ps.iparm[18])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--direction", default="+t")
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args(argv)
    from beamfem import runtime
    runtime.configure()
    from beamfem.assembly import apply_dirichlet_scaled
    from pipelines import pull_refine as PR
    from pipelines import pull_setup as PS
    from pipelines.equilibrate import load_network
    from pipelines.mechanics import static_solver
    print(f"machine: {os.popen('lscpu').read().split('Model name:')[1].split(chr(10))[0].strip()}; "
          f"commit {os.popen(f'git -C {ROOT} rev-parse --short HEAD').read().strip()}")
    print(f"{'run':34s} {'system':>8s} {'n':>7s} {'nnz':>8s} {'MFlop':>6s} {'factor s':>8s} {'solve s':>7s} {'residual':>8s} {'max dx':>8s}")
    for run in a.runs:
        net, _, _ = load_network(run / "equilibrated.h5", "equilibrate", {"pull": {"refine_near": [2.0]}})
        setup = PR.cached_local_setup(run, PS.PullSetup(net))
        mech = setup.mechanics()
        R, K = mech._evaluate(None, 1e4, True, anchored=False)
        _, f = setup.unit_force_vector(a.direction)
        R = R - 0.5 * f  # the first level's residual: 0.5 pN more
        R[mech.masks[2]] = 0.0
        free = mech.masks.free
        systems = {"fixed": apply_dirichlet_scaled(K.copy(), R.copy(), mech.masks)[0], "free": free.matrix(K)}
        rhs = {"fixed": -R, "free": free.restrict(-R)}
        solvers = {k: static_solver(single=True) for k in systems}  # the pull's solver
        times = {k: ([], []) for k in systems}
        x = {}
        for rep in range(a.repeats + 1):  # the first: the analysis (ordering, symbolic factorization)
            for k, A in systems.items():
                t0 = time.process_time()
                solvers[k].factorize(A)
                t1 = time.process_time()
                x[k] = solvers[k].solve(rhs[k])
                t2 = time.process_time()
                if rep:
                    times[k][0].append(t1 - t0)
                    times[k][1].append(t2 - t1)
        dx = np.abs(x["fixed"] - free.expand(x["free"])).max() / np.abs(x["fixed"]).max()

        def relres(k):  # the refined solve's relative residual (inf-norms), against its system
            return np.abs(systems[k] @ x[k] - rhs[k]).max() / np.abs(rhs[k]).max()
        for k, A in systems.items():
            print(f"{str(run)[-34:]:34s} {k:>8s} {A.shape[0]:7d} {A.nnz:8d} {pardiso_mflop(A):6d} "
                  f"{np.median(times[k][0]):8.3f} {np.median(times[k][1]):7.3f} {relres(k):8.1e} "
                  f"{dx if k == 'free' else 0.0:8.1e}",
                  flush=True)


if __name__ == "__main__":
    main()
