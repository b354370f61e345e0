"""Passing a snap-through: the pull's pseudo-time relaxation, its settings against cost.

    python benchmarks/bench_relax.py RUN_DIR [--direction +t] [--before 3] [--at 4]
           [--variants base,iter10,loose,iter10_loose]

Loads ``RUN_DIR/equilibrated.h5``, continues the static pull (``pull._reach_level``) to
``--before`` pN, then, from that same state for every variant, solves the level ``--at`` pN the
way the pull does after its cuts: the pseudo-time relaxation (``Mechanics.relax``) followed by its
regularized Newton finish.  Variants (``step_tol_res`` = Newton tolerance of the pseudo-time
steps relative to the force, ``step_max_iter`` = their iteration cap; the end state is always
converged to ``pull.tol_res``):

* ``base``: 1e-10 and 25 (a tight tolerance, the old iteration cap);
* ``iter8`` / ``iter10``: 1e-10, 8 / 10;   ``loose``: 1e-6, 25;   ``iter10_loose``: 1e-6, 10;   ``loose4``: 1e-4, 25.

Prints a table: Newton iterations (attempted, i.e. failed steps included), pseudo-time steps,
halvings, wall and CPU seconds, final static residual, and the largest node distance to the
``base`` end state (the same equilibrium or another one).
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from beamfem import runtime  # noqa: E402  (the CLI's runtime settings: docs/runtime.md)

runtime.configure()

VARIANTS = {"base": (None, None), "iter8": (None, 8), "iter10": (None, 10), "loose": (1e-6, None), "iter10_loose": (1e-6, 10),
            "loose4": (1e-4, None)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--direction", default="+t")
    ap.add_argument("--before", type=float, default=3.0, help="last level solved by continuation, pN")
    ap.add_argument("--at", type=float, default=4.0, help="the level past the limit point, pN")
    ap.add_argument("--variants", default="base,iter10,loose,iter10_loose")
    a = ap.parse_args(argv)

    from beamfem.newton import NewtonFailure
    from pipelines import pull as P
    from pipelines.equilibrate import load_network

    net, _, _ = load_network(a.run_dir / "equilibrated.h5", "equilibrate")
    setup = P.PullSetup(net)
    p = setup.p
    mech = setup.mechanics()
    _, f_unit = setup.unit_force_vector(a.direction)
    t0 = time.perf_counter()
    F_prev = 0.0
    for F in [f for f in p["levels"] if f <= a.before] + ([a.before] if a.before not in p["levels"] else []):
        P._reach_level(setup, mech, f_unit, F_prev, F, "")
        F_prev = F
    print(f"continuation to {a.before:g} pN: {time.perf_counter() - t0:.1f} s wall, "
          f"{mech.counters.get('iterations', 0)} Newton iterations", flush=True)
    start = setup.model.state()
    mech.external = a.at * f_unit
    rows, ends = [], {}
    for name in a.variants.split(","):
        step_tol, step_iter = VARIANTS[name]
        setup.model.set_state(start)
        mech.counters = {}
        w0, c0 = time.perf_counter(), time.process_time()
        try:
            st = mech.relax(a.at, p["tol_res"], dt0=p["dt"], h_newton=p["regularization_time"],
                            max_iter=p["max_iter"], max_steps=p["relax_steps"],
                            step_tol_res=step_tol, step_max_iter=step_iter)
            ok, msg = True, ""
        except NewtonFailure as err:
            st, ok, msg = {"steps": -1, "halvings": -1}, False, str(err)[:60]
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        rn, _ = mech.residual_norms()
        ends[name] = setup.model.node_r.copy()
        dist = float(np.nanmax(np.abs(ends[name] - ends.get("base", ends[name]))))  # NaN: middle nodes
        rows.append(f"| {name} | {step_tol or p['tol_res']:g} | {step_iter or p['max_iter']} | "
                    f"{mech.counters.get('iterations', 0)} | {st['steps']} | {st['halvings']} | {wall:.0f} | "
                    f"{cpu:.0f} | {rn:.2e} | {dist:.1e} | {'yes' if ok else 'no: ' + msg} |")
        print(rows[-1], flush=True)
    print(f"\nRelaxation at {a.at:g} pN after continuation to {a.before:g} pN ({a.run_dir}, {a.direction}; "
          f"tol_res {p['tol_res']:g} x F)\n")
    print("| variant | step tol (x F) | step max its | Newton its (attempted) | steps | halvings | wall s | "
          "CPU s | final residual pN | max node distance to base, um | converged |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
