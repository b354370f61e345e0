"""One pull tangent's factorization against the discretization of the network.

    python benchmarks/bench_factor_sizes.py RUN [RUN ...] [--repeats 5]

For each run directory (``equilibrated.h5``; no refinement near the load): the static pull's
first Newton matrix at the equilibrium (K + C/h with the pinned shell's Dirichlet rows, the +t
set-up of the quasi-static protocol) factored and solved by the pull's solver (float32 Cholesky of
the symmetric part, refined in double), ``--repeats`` times; the median CPU seconds, the matrix
size and the backend that served.  One thread.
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    from beamfem import runtime
    runtime.configure()
    from beamfem.assembly import apply_dirichlet_scaled
    from pipelines.config import load_yaml
    from pipelines.pull import EQUILIBRATED, load_network
    from pipelines.pull_setup import PullSetup
    cfg = load_yaml(ROOT / "configs" / "paper.yaml")
    cfg["protocol"] = "quasi-static"
    print(f"machine: {os.popen('lscpu').read().split('Model name:')[1].split(chr(10))[0].strip()}")
    print(f"{'run':40s} {'elements':>8s} {'n':>7s} {'nnz':>8s} {'backend':>15s} {'factor+solve s':>14s}")
    for run in a.runs:
        net, _, _ = load_network(run / EQUILIBRATED, "equilibrate", cfg)
        mech = PullSetup(net, None, None).mechanics()
        R, K = mech._evaluate(None, 1e4, True, anchored=False)
        R[mech.masks[2]] = 0.0
        apply_dirichlet_scaled(K, R.copy(), mech.masks)
        s, times = mech.solver, []
        for _ in range(a.repeats + 1):  # the first: the analysis (ordering, symbolic factorization)
            t = time.process_time()
            s.factorize(K)
            s.solve(-R)
            times.append(time.process_time() - t)
        print(f"{str(run):40s} {net.model.elements.n:8d} {K.shape[0]:7d} {K.nnz:8d} {s.name:>15s} "
              f"{np.median(times[1:]):14.3f}", flush=True)


if __name__ == "__main__":
    main()
