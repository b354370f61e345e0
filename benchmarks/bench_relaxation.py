"""The pseudo-time relaxation: steps converged to the end tolerance against relative step tolerances.

    python benchmarks/bench_relaxation.py equilibrate RUN_DIR [--refine 2] [--variants absolute,rtol0.1]
    python benchmarks/bench_relaxation.py level RUN_DIR --direction D --before F0 --at F1 [--variants ...]

``equilibrate``: the equilibrate stage's static relaxation of ``RUN_DIR/assembled.h5`` (every
element halved ``--refine`` times first, as ``equilibrate.refine``), from the same state for every
variant.  ``level``: a pull level past a limit point: the static continuation (``pull._reach_level``)
up to ``--before`` pN, then from that state the relaxation at ``--at`` pN, as the pull does after
its step cuts.  Variants of ``Mechanics.relax`` (implicit Euler steps, at most ``step_max_iter``
= 8 Newton iterations each): ``absolute`` (every step converged to the end tolerance, with the
increment test) and ``rtolX`` (``step_rtol`` = X: a step converged once its residual is below X
times the static residual at its start).  Every variant runs in its
own process (``--one`` runs one variant in this process), one numba/MKL thread each unless
``--threads`` is given; they run one after the other, so CPU and wall times compare.

Prints one table row per variant: linear solves (tangents factored), accepted steps, rejected
steps, wall and CPU seconds, final static residual, elastic energy, and the largest node distance
to the first variant's end state (the same equilibrium, or another one).
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


SOLVER_OPTIONS = {"single": {"single": True}, "est": {"estimate_increment": True}, "reuse": {"reuse_factors": True}}


def _variant(name):
    """(step_rtol, Mechanics options) of a variant name: ``absolute`` or ``rtolX`` (step_rtol None
    or X), then ``+single``, ``+est``, ``+reuse`` (the pull's solver settings)."""
    head, *opts = name.split("+")
    if head == "absolute":
        rtol = None
    elif head.startswith("rtol"):
        rtol = float(head[4:])
    else:
        raise SystemExit(f"unknown variant {name!r}")
    if any(o not in SOLVER_OPTIONS for o in opts):
        raise SystemExit(f"unknown option in {name!r} (known: {sorted(SOLVER_OPTIONS)})")
    return rtol, {k: v for o in opts for k, v in SOLVER_OPTIONS[o].items()}


def run_one(a, name, out):
    from beamfem import runtime
    runtime.configure()
    from beamfem.newton import NewtonFailure
    from pipelines.equilibrate import load_network
    from pipelines.mechanics import Mechanics
    from pipelines.network.refine import refined

    rtol, mopts = _variant(name)
    w0, c0 = time.perf_counter(), time.process_time()
    if a.mode == "equilibrate":
        net, _, _ = load_network(a.run_dir / "assembled.h5", "assemble")
        for _ in range(a.refine):
            net, _ = refined(net, range(len(net.model.filaments)))
        e = net.scene.equilibrate
        mech = Mechanics(net, mixed=e["newton"] == "mixed", **mopts)
        scale, tol = 1.0, e["tol"]
        opts = dict(dt0=e["dt"], growth=e["growth"], h_newton=e["regularization_time"], max_steps=e["max_steps"],
                    max_halvings=e["max_halvings"], max_iter=e["max_iter"])
        step_iter = e["step_max_iter"]
        model = net.model
    else:
        from pipelines import pull_continuation as PC
        from pipelines import pull_setup as PS
        net, _, _ = load_network(a.run_dir / "equilibrated.h5", "equilibrate")
        setup = PS.PullSetup(net)
        p = setup.p
        mech = setup.mechanics()
        _, f_unit = setup.unit_force_vector(a.direction)
        F_prev = 0.0
        for F in [f for f in p["levels"] if f <= a.before] + ([a.before] if a.before not in p["levels"] else []):
            PC._reach_level(setup, mech, f_unit, F_prev, F, "")
            F_prev = F
        mech.external = a.at * f_unit
        scale, tol = a.at, p["tol_res"]
        opts = dict(dt0=p["dt"], h_newton=p["regularization_time"], max_iter=p["max_iter"], max_steps=p["relax_steps"])
        step_iter = p["relax_step_max_iter"]
        model = setup.model
    prep = time.perf_counter() - w0
    mech.counters = {}
    w0, c0 = time.perf_counter(), time.process_time()
    ok, msg = True, ""
    try:
        st = mech.relax(scale, tol, step_max_iter=step_iter, step_rtol=rtol, **opts)
    except NewtonFailure as err:
        st, ok, msg = {"steps": -1, "halvings": -1}, False, str(err)[:80]
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    rn, _ = mech.residual_norms()
    np.save(out.with_suffix(".npy"), model.node_r)
    out.write_text(json.dumps({"name": name, "tangents": mech.counters.get("tangents", 0),
                               "iterations": mech.counters.get("iterations", 0), "steps": st["steps"],
                               "halvings": st["halvings"], "wall": wall, "cpu": cpu, "prep": prep, "residual": rn,
                               "energy": mech.elastic_energy(), "ok": ok, "msg": msg}))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("equilibrate", "level"))
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--refine", type=int, default=2)
    ap.add_argument("--direction", default="+t")
    ap.add_argument("--before", type=float, default=3.0)
    ap.add_argument("--at", type=float, default=4.0)
    ap.add_argument("--variants", default="absolute,rtol0.1")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--tmp", type=Path, default=Path("/tmp/bench_relaxation"))
    a = ap.parse_args(argv)
    a.tmp.mkdir(parents=True, exist_ok=True)
    if a.one:
        return run_one(a, a.one, a.tmp / f"{a.one}.json")
    env = {**os.environ, "NUMBA_NUM_THREADS": str(a.threads), "MKL_NUM_THREADS": str(a.threads),
           "OMP_NUM_THREADS": str(a.threads)}
    rows, first = [], None
    for name in a.variants.split(","):
        cmd = [sys.executable, __file__, *[x for x in (argv or sys.argv[1:])], "--one", name]
        subprocess.run(cmd, check=True, env=env)
        r = json.loads((a.tmp / f"{name}.json").read_text())
        end = np.load(a.tmp / f"{name}.npy")
        first = end if first is None else first
        dist = float(np.nanmax(np.abs(end - first)))
        rows.append(f"| {name} | {r['tangents']} | {r['steps']} | {r['halvings']} | {r['wall']:.1f} | {r['cpu']:.1f} | "
                    f"{r['residual']:.2e} | {r['energy']:.10g} | {dist:.1e} | {'yes' if r['ok'] else 'no: ' + r['msg']} |")
        print(rows[-1], flush=True)
    what = (f"equilibrate {a.run_dir}/assembled.h5, refine {a.refine}" if a.mode == "equilibrate" else
            f"pull level {a.at:g} pN after continuation to {a.before:g} pN ({a.run_dir}, {a.direction})")
    print(f"\n{what}; {a.threads} thread(s)\n")
    print("| variant | tangents factored | steps | rejected / halved | wall s | CPU s | final residual | "
          "elastic energy aJ | max node distance to first, um | converged |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
