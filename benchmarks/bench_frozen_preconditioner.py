"""Can the far field be factored once per network?  GMRES on a pull's tangents preconditioned by
the factors of the equilibrated network's tangent K0, against a fresh factorization per tangent.

    python benchmarks/bench_frozen_preconditioner.py RUN_DIR [--direction +t] [--levels 1,10,50,100]
           [--rtol 1e-4] [--max-solves 200]

Pulls ``RUN_DIR/equilibrated.h5`` along the direction with the pull stage's own continuation
(``pipelines.pull_continuation._reach_level``) and, at the equilibrated state and at every listed level, takes
the iteration matrix of the next Newton step (``K + C/h`` with the Dirichlet rows, exactly what the
pull factors).  K0's factors (the pull's solver: float32 Cholesky of the symmetric part) are kept;
at each level the system ``K x = b`` (b = the residual at a slightly higher force, the next
Newton right-hand side) is solved

* fresh: ``factorize(K)`` + ``solve`` with the pull's checked solver (refined against K to its
  ``REFINE_RTOL``);
* frozen: flexible GMRES (``beamfem._krylov.fgmres``) on K preconditioned by K0's factors, to the
  relative residual ``--rtol`` (the refinement's own target), at most ``--max-solves``.

Prints per level: fresh seconds, GMRES preconditioner solves and seconds, and the ratio.  One
thread.  Needs PARDISO (x86-64).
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


def iteration_matrix(mech, h):
    """(K + C/h with the Dirichlet rows, the static residual) at the current state (copies)."""
    from beamfem.assembly import apply_dirichlet_scaled
    R, K = mech._evaluate(None, h, True, anchored=False)
    R[mech.masks[2]] = 0.0
    apply_dirichlet_scaled(K, R.copy(), mech.masks)
    return K.copy(), R


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--direction", default="+t")
    ap.add_argument("--levels", default="1,10,50,100")
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("--max-solves", type=int, default=200)
    a = ap.parse_args(argv)

    from beamfem import _krylov, runtime
    from pipelines import pull_continuation as PC
    from pipelines import pull_setup as PS
    from pipelines.equilibrate import load_network
    from pipelines.mechanics import static_solver
    runtime.configure()

    net, _, _ = load_network(a.run_dir / "equilibrated.h5", "equilibrate")
    setup = PS.PullSetup(net)
    p = setup.p
    mech = setup.mechanics()
    _, f_unit = setup.unit_force_vector(a.direction)
    h = p["regularization_time"]
    frozen = static_solver(single=True)
    K0, _ = iteration_matrix(mech, h)
    t0 = time.perf_counter()
    frozen.factorize(K0)
    t_k0 = time.perf_counter() - t0
    fresh = static_solver(single=True)
    fresh.factorize(K0)  # the analysis of the pattern, outside the timings
    wanted = [float(x) for x in a.levels.split(",")]
    rows, F_prev = [], 0.0
    n_free = int((~mech.fixed).sum())
    print(f"{a.run_dir} {a.direction}: n = {K0.shape[0]} ({n_free} free), nnz = {K0.nnz}; K0 factored in {t_k0:.2f} s",
          flush=True)
    for F in [0.0] + [f for f in p["levels"] if f <= max(wanted)]:
        if F > 0:
            PC._reach_level(setup, mech, f_unit, F_prev, F, "")
            F_prev = F
        if F not in wanted and F != 0.0:
            continue
        nxt = F + 0.5
        mech.external = nxt * f_unit
        K, R = iteration_matrix(mech, h)
        mech.external = F * f_unit
        b = -R
        t0 = time.perf_counter()
        fresh.factorize(K)
        x = fresh.solve(b)
        t_fresh = time.perf_counter() - t0
        nb = float(np.abs(b).max())

        def accept(d, r):
            return float(np.abs(r).max()) <= a.rtol * nb
        t0 = time.perf_counter()
        y, r, solves, ok = _krylov.fgmres(K.__matmul__, frozen.solve, b, a.max_solves, accept)
        t_gm = time.perf_counter() - t0
        err = float(np.abs(y - x).max() / max(np.abs(x).max(), 1e-300)) if y is not None else np.nan
        rows.append(f"| {F:g} | {t_fresh:.3f} | {solves}{'' if ok else ' (not converged)'} | {t_gm:.3f} | "
                    f"{t_gm / t_fresh:.2f} | {err:.1e} |")
        print(rows[-1], flush=True)
    print(f"\nK0 factors (equilibrated state) as GMRES preconditioner, relative residual {a.rtol:g}\n")
    print("| level, pN | fresh factorization + solve, s | GMRES solves with K0 | GMRES s | ratio | rel. difference of x |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
