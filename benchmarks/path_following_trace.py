"""One static pull level reached by load-point displacement control, traced, against the pull's own
cut-and-relax; the measurement behind docs/benchmarks.md section 35.

    git worktree add ../pf 6888f7c
    PYTHONPATH=../pf python benchmarks/path_following_trace.py RUN/equilibrated.h5 --direction=-t \\
        --before 1 --at 2 [--set '{pull: {refine_near: [2.0]}}']

Displacement control (``beamfem.path_following``) was measured and not kept, so this script needs
the checkout of commit 6888f7c on ``PYTHONPATH``.  The network of RUN (with ``--set``) is pulled
with the pull's continuation up to ``--before`` pN; from there ``to_force`` steps the load point's
displacement towards ``--at`` pN, printing every waypoint (prescribed displacement d, um; the force
reached, pN; Newton iterations; the solver's fallbacks so far, which grow where a Cholesky fails
on an indefinite tangent; whether the tangent at the waypoint's equilibrium is positive definite;
the residual norms), then the dead-load solve at ``--at``.  Then, from
the same start, the pull's own level (cuts and relaxation).  For each end state: u.f (um), whether
the tangent's symmetric part is positive definite (a Cholesky), and the total potential
U - F d (aJ).
"""
import argparse
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import yaml  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("equilibrated")
    ap.add_argument("--direction", default="-t")
    ap.add_argument("--before", type=float, required=True)
    ap.add_argument("--at", type=float, required=True)
    ap.add_argument("--set", type=yaml.safe_load, default={})
    a = ap.parse_args(argv)
    try:
        from beamfem import path_following as PF
    except ImportError:
        sys.exit("beamfem.path_following is not in this checkout: put a worktree of commit 6888f7c on PYTHONPATH")
    from beamfem import newton as NW, post
    from beamfem.linsolve.pardiso import PardisoSolver
    from pipelines import pull_continuation as PC
    # after the packages of PYTHONPATH's checkout are imported: bench_hard_level puts this
    # repository first on sys.path
    from bench_hard_level import continued
    setup, mech, v, f, prev = continued(a.equilibrated, a.set, a.direction, a.before)
    p, m = setup.p, setup.model
    start = m.state()

    def g():
        return float((post.point_values(m, setup.element, setup.xi)["position"] - setup.load_point0) @ v)

    def positive_definite():
        _, K = mech._evaluate(None, p["regularization_time"], True, anchored=False)
        A = mech.masks.free.matrix(K) if getattr(mech.masks, "free", None) is not None else K
        try:
            PardisoSolver(2).factorize(((A + A.T) * 0.5).tocsr())
            return True
        except np.linalg.LinAlgError:
            return False

    def report(name, c0, it0):
        print(f"{name}: {mech.counters.get('iterations', 0) - it0} iterations, {time.process_time() - c0:.1f} CPU s, "
              f"u.f {g():.5f} um, positive definite {positive_definite()}, "
              f"U - F d {mech.elastic_energy() - a.at * g():.6f} aJ", flush=True)

    history = []
    NW._observers.append(lambda it, rn, target: history.append(rn))

    def set_force(F):
        mech.external = F * f

    def solve(control):
        history.clear()
        k = mech.newton_static(p["regularization_time"], max(control.load_factor, a.at), PC.PATH_TOL,
                               PC.PATH_MAX_ITER, redo_ordinary=False, stall_after=p["stall_after"],
                               tol_inc=PC.PATH_TOL, border=control)
        print(f"  waypoint d = {control.target:.4f} um: F = {control.load_factor:.4f} pN, {k} iterations, "
              f"fallbacks {mech.solver.fallbacks}, tangent positive definite {positive_definite()}; ||R||: "
              + " ".join(f"{x:.1e}" for x in history), flush=True)
        return k

    print(f"{a.equilibrated} {a.direction}: {m.elements.n} elements, from {prev:g} to {a.at:g} pN", flush=True)
    c0, it0 = time.process_time(), mech.counters.get("iterations", 0)
    control = PF.LoadPointControl(f, g, set_force, prev)
    try:
        out = PF.to_force(solve, control, a.at, PC.PATH_STEPS, m.state, m.set_state)
        print(f"  landed: {out}")
        set_force(a.at)
        try:
            mech.newton_static(p["regularization_time"], a.at, p["tol_res"], p["max_iter"],
                               stall_after=p["stall_after"])
            report("displacement control, then the dead load", c0, it0)
        except NW.NewtonFailure as err:
            print(f"  the dead load at {a.at:g} pN from the landing: {err}")
    except NW.NewtonFailure as err:
        print(f"  displacement control failed: {err}")
    m.set_state(start)
    set_force(prev)
    setup.p = {**p, "path_following": False}
    c0, it0 = time.process_time(), mech.counters.get("iterations", 0)
    PC._reach_level(setup, mech, f, prev, a.at, "")
    report("the pull's level (cuts, relaxation)", c0, it0)


if __name__ == "__main__":
    main()
