"""The first levels of a paper-scale static pull with Newton as the library runs it and with an
energy backtracking line search on every Newton step (measured, not kept: docs/benchmarks.md
section 21).

    python benchmarks/bench_pull_start.py RUN_DIR --direction=+n1 --levels 4 --variant newton|linesearch

Loads ``RUN_DIR/equilibrated.h5`` with ``configs/paper.yaml``'s pull section, continues through
the first ``--levels`` recorded levels (``pull_continuation._reach_level``, one thread) and prints
per level the Newton iterations, the CPU seconds so far and the first residuals.  ``linesearch``:
after the rotation cap, the step ``a du`` with the first a = 1, 1/2, ... 1/128 that satisfies
Armijo's condition on the potential energy (elastic energy minus the work of the dead load).
"""
import argparse
import os
import sys
import time
from pathlib import Path

for k in ("NUMBA_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(k, "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--direction", default="+n1")
    ap.add_argument("--levels", type=int, default=4)
    ap.add_argument("--variant", choices=("newton", "linesearch"), default="newton")
    a = ap.parse_args(argv)
    import numpy as np

    from beamfem import post, runtime
    runtime.configure()
    from beamfem.newton import observe
    from pipelines import pull_continuation as pc
    from pipelines.config import load_yaml
    from pipelines.pull import EQUILIBRATED, load_network
    from pipelines.pull_setup import PullSetup
    net, _, _ = load_network(a.run_dir / EQUILIBRATED, "equilibrate", load_yaml(ROOT / "configs" / "paper.yaml"))
    setup = PullSetup(net, None, None)
    mech = setup.mechanics()
    mech.watch_rotations = True
    v, f_unit = setup.unit_force_vector(a.direction)
    m, x0 = setup.model, setup.load_point0

    def potential():
        F = float(f_unit @ mech.external) / float(f_unit @ f_unit)
        x = post.point_values(m, setup.element, setup.xi)["position"]
        return mech.elastic_energy() - F * float(v @ (x - x0))
    cap = mech._limit

    def searched(du):
        du = cap(du)
        R = mech.static_residual()
        R[mech.fixed] = 0.0
        slope = float(R @ du)
        if slope >= 0.0:
            return du
        saved, p0, step = m.state(), potential(), 1.0
        for _ in range(8):
            m.apply_increment(step * du)
            p = potential()
            m.set_state(saved)
            if np.isfinite(p) and p <= p0 + 1e-4 * step * slope:
                break
            step *= 0.5
        return step * du
    if a.variant == "linesearch":
        mech._limit = searched
    trace, F_prev, c0 = [], 0.0, time.process_time()
    print("| level, pN | Newton iterations | CPU s so far | first residuals, pN |\n|---|---|---|---|")
    with observe(lambda it, rn, tg: trace.append(rn)):
        for F in setup.p["levels"][:a.levels]:
            trace.clear()
            its = pc._reach_level(setup, mech, f_unit, F_prev, F, "")
            F_prev = F
            print(f"| {F:g} | {its} | {time.process_time() - c0:.1f} | " + " ".join(f"{x:.1e}" for x in trace[:5]) + " |",
                  flush=True)


if __name__ == "__main__":
    main()
