"""The far field's tangent frozen at the equilibrium: how fast would Newton converge?

    python benchmarks/bench_frozen_far.py RUN --direction +n2 [--at 0.5,2,10,30] [--radii 1,1.5,2,3]

RUN: a paper-scale run directory with ``equilibrated.h5`` (its ``refined_near.h5`` is used or made,
as a pull does).  The static pull in DIRECTION (quasi-static protocol, the config's levels) is
continued level by level; at each level of ``--at`` the tangent K of the equilibrium there is
compared with K~, the same tangent with every element (and crosslink on such an element) whose
centre is farther than R from the load point replaced by its tangent at the equilibrated state.
Newton with K~ (or K~ as a preconditioner, or a far field condensed once per network) converges
at the rate of the spectral radius of I - K~^-1 K, estimated by 15 power iterations from a random
vector (PARDISO LU of K~).  Also printed: the elements within R, their DOFs and the interface (free
DOFs shared by near and far elements).  One thread.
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
    ap.add_argument("run", type=Path)
    ap.add_argument("--direction", default="+n2")
    ap.add_argument("--at", default="0.5,2,10,30")
    ap.add_argument("--radii", default="1,1.5,2,3")
    a = ap.parse_args(argv)
    from beamfem import runtime
    runtime.configure()
    from beamfem.linsolve.backends import BACKENDS
    from pipelines import pull_continuation as pc
    from pipelines.assemble import Progress
    from pipelines.config import load_yaml
    from pipelines.pull import EQUILIBRATED, load_network
    from pipelines.pull_refine import cached_local_setup
    from pipelines.pull_setup import PullSetup, centre_positions

    at = {float(x) for x in a.at.split(",")}
    radii = [float(x) for x in a.radii.split(",")]
    cfg = load_yaml(ROOT / "configs" / "paper.yaml")
    cfg["protocol"] = "quasi-static"
    cfg.setdefault("numerics", {}).setdefault("pull", {})["tol_res"] = 1e-8
    net, _, _ = load_network(a.run / EQUILIBRATED, "equilibrate", cfg)
    setup = cached_local_setup(a.run, PullSetup(net, None, None), False)
    m, mech = setup.model, setup.mechanics()
    free = ~setup.fixed
    fidx = np.nonzero(free)[0]
    h = setup.p["regularization_time"]

    def parts():
        _, kt = m.evaluate(True, None)
        _, xb = mech.links.evaluate(True, None)
        _, db = mech.drag.evaluate(m.state(), h, True)
        return kt.copy(), [b.copy() for b in xb], [b.copy() for b in db]

    kt0, xb0, _ = parts()
    box = np.asarray(setup.net.scene.box, float)
    d = centre_positions(m) - setup.load_point0
    d -= box * np.round(d / box)
    dist = np.linalg.norm(d, axis=1)
    host = np.asarray(mech.links.elem)
    edofs, ldofs = m.elements.dofs, mech.links.dofmaps[0]
    print(f"machine: {os.popen('lscpu').read().split('Model name:')[1].split(chr(10))[0].strip()}; "
          f"{m.elements.n} elements, {int(free.sum())} free DOFs")
    print(f"{'F pN':>6s} {'R um':>5s} {'near el.':>8s} {'near DOFs':>9s} {'interface':>9s} {'rate':>9s}")

    def interface(ne, nl):
        tn, tf = np.zeros(m.ndof, bool), np.zeros(m.ndof, bool)
        tn[edofs[ne].ravel()] = tn[ldofs[nl].ravel()] = True
        tf[edofs[~ne].ravel()] = tf[ldofs[~nl].ravel()] = True
        return int((tn & tf & free).sum()), int((tn & free).sum())

    def analyse(F):
        kt, xb, db = parts()
        K = mech.full_asm.matrix([kt] + db + xb).tocsr()[fidx][:, fidx].tocsr()
        for R in radii:
            ne = dist < R
            nl = ne[host].any(axis=1)
            Kt = mech.full_asm.matrix([np.where(ne[:, None, None], kt, kt0)] + db +
                                      [np.where(nl[:, None, None], xb[0], xb0[0])]).tocsr()[fidx][:, fidx].tocsr()
            s = BACKENDS["pardiso"]()
            s.factorize(Kt)
            x = np.random.default_rng(0).standard_normal(K.shape[0])
            x /= np.linalg.norm(x)
            norms = []
            for _ in range(15):
                y = x - s.solve(K @ x)
                norms.append(np.linalg.norm(y))
                x = y / norms[-1]
            s.release()
            ni, nn = interface(ne, nl)
            print(f"{F:6g} {R:5g} {int(ne.sum()):8d} {nn:9d} {ni:9d} {np.median(norms[-5:]):9.3g}", flush=True)

    class Record:
        rows = []

        def record(self, F, iterations):
            if F in at:
                analyse(F)
            if F >= max(at):
                raise StopIteration

    _, f_unit = setup.unit_force_vector(a.direction)
    t0 = time.process_time()
    try:
        pc._static_levels(setup, mech, f_unit, Record(), Progress(len(setup.p["levels"]), "pull", False))
    except StopIteration:
        pass
    print(f"CPU {time.process_time() - t0:.0f} s")


if __name__ == "__main__":
    main()
