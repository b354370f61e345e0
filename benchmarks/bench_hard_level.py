"""One hard pull level (past a limit point) under variants of the pull's step-cutting settings.

    python benchmarks/bench_hard_level.py EQUILIBRATED_H5 --direction=-n1 --before 70 --at 80
        [--set '{refine_near: [2.0, 1.0, 0.5]}'] [--variants 'base={}' 'iter12={max_iter: 12}' ...]

The network of ``EQUILIBRATED_H5`` (with the ``pull`` keys of ``--set``; ``refine_near`` refines
it near the load point first, as the pull stage does) is pulled along ``--direction`` with the
pull's own continuation (``pipelines.pull_continuation._reach_level``) up to ``--before`` pN; from that state
each variant (``name={pull keys}``, YAML) reaches ``--at`` pN, one after the other in this process
(one thread).  Printed per variant: Newton iterations and tangents of all attempts (failed ones
too: ``Mechanics.counters``), CPU seconds, the final static residual, and the largest node distance
to the first variant's end state (the same equilibrium: round-off; another: visibly more).
``--trace``: also every attempt of the variants' level as it ends (the continuation's trial
force, the relaxation's pseudo-time steps dt and its regularized Newton finish: Newton
iterations, converged or not).
"""
import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import yaml  # noqa: E402


def variant(text):
    name, _, body = text.partition("=")
    return name, (yaml.safe_load(body) or {})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("equilibrated", type=Path)
    ap.add_argument("--direction", default="-n1")
    ap.add_argument("--before", type=float, required=True)
    ap.add_argument("--at", type=float, required=True)
    ap.add_argument("--set", type=yaml.safe_load, default={})
    ap.add_argument("--variants", type=variant, nargs="+", default=[("base", {})])
    ap.add_argument("--trace", action="store_true", help="print every attempt of the level")
    a = ap.parse_args(argv)

    from pipelines import pull_continuation as PC
    setup, mech, _, f, prev = continued(a.equilibrated, {"pull": a.set}, a.direction, a.before)
    start = setup.model.state()
    base_p = dict(setup.p)
    if a.trace:
        trace_attempts()
    print(f"{a.equilibrated} {a.direction}: {setup.model.elements.n} elements, from {prev:g} to {a.at:g} pN; "
          f"machine {os.popen('lscpu').read().split('Model name:')[1].split(chr(10))[0].strip()}", flush=True)
    print(f"{'variant':12s} {'iterations':>10s} {'tangents':>8s} {'CPU s':>7s} {'residual':>9s} {'max |dr| um':>11s}")
    ref = None
    for name, keys in a.variants:
        setup.p = {**base_p, **keys}
        setup.model.set_state(start)
        mech = setup.mechanics()
        mech.watch_rotations = True
        c0 = time.process_time()
        try:
            PC._reach_level(setup, mech, f, prev, a.at, "")
            ok = True
        except PC.PullError as err:
            ok = False
            print(f"{name:12s} failed: {err}")
        cpu = time.process_time() - c0
        if not ok:
            continue
        r = setup.model.node_r[setup.model.node_boundary].copy()
        ref = r if ref is None else ref
        rn, _ = mech.residual_norms()
        print(f"{name:12s} {mech.counters.get('iterations', 0):10d} {mech.counters.get('tangents', 0):8d} "
              f"{cpu:7.1f} {rn:9.2e} {np.abs(r - ref).max():11.2e}", flush=True)


def continued(equilibrated, config, direction, before):
    """The pull set-up of ``equilibrated`` (with ``config``; refined near the load as the pull
    stage does) continued along ``direction`` with the pull's own continuation through its levels
    up to ``before`` pN: (setup, mechanics, unit vector, unit force vector, the last level)."""
    from beamfem import runtime
    runtime.configure()
    from pipelines import pull_continuation as PC
    from pipelines import pull_refine as PR
    from pipelines import pull_setup as PS
    from pipelines.equilibrate import load_network
    net, _, _ = load_network(equilibrated, "equilibrate", config)
    setup = PS.PullSetup(net)
    if setup.p["refine_near"]:
        setup = PR.locally_refined_setup(setup, setup.p["refine_near"])
    mech = setup.mechanics()
    mech.watch_rotations = True
    v, f = setup.unit_force_vector(direction)
    prev = 0.0
    for F in [F for F in setup.p["levels"] if F <= before]:
        PC._reach_level(setup, mech, f, prev, F, "")
        prev = F
    return setup, mech, v, f, prev


def trace_attempts():
    """Print each continuation attempt, relaxation step and Newton finish as it ends."""
    from pipelines import mechanics as M
    from pipelines import pull_continuation as PC

    def wrap(cls, name, label, value):
        inner = getattr(cls, name)

        def traced(self, *args, **kw):
            mech = getattr(self, "mech", self)
            before, ok = mech.counters.get("iterations", 0), False
            try:
                out = inner(self, *args, **kw)
                ok = True
                return out
            finally:
                print(f"  {label} {value(args):.4g}: {mech.counters.get('iterations', 0) - before} iterations, "
                      f"{'converged' if ok else 'failed'}", flush=True)
        setattr(cls, name, traced)
    wrap(PC._LevelHooks, "attempt", "attempt at F =", lambda args: args[0].value)
    wrap(PC._LevelHooks, "relax", "relaxation at F =", lambda args: args[0].value)
    wrap(M.Mechanics, "step", "  pseudo-time step dt =", lambda args: args[0])
    wrap(M.Mechanics, "newton_static", "  regularized Newton, h =", lambda args: args[0])


if __name__ == "__main__":
    main()
