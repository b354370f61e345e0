"""One Brownian step of a late assembly: its factorization and its first Newton update.

    python benchmarks/bench_assemble_step.py RUN/r000/assembled.h5 [--repeats 4]

From an ``assembled.h5`` (the network after its last step), the next step's Newton matrix at the
start state (tangent + drag, the noise of step ``step`` of realization 0's streams):

* its factorization as the assembly does it (float32 Cholesky of the symmetric part, PARDISO):
  the median of ``--repeats`` refactorizations, the factor's entries and GFlop (PARDISO's iparm
  18 and 19, asked for before the analysis) and the rate;
* the first Newton update ``du = -K^-1 R``: its largest rotation component, before and after the
  step's rotation cap (``StepSettings.max_rotation``, which scales the whole increment) and how
  many rotation components exceed it, the
  residual norm before and after, and where that residual then sits: the largest force norm of
  a filament element and of a crosslink, and how many of each exceed 10 pN.

One thread; prints the machine and the commit.
"""
import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
for _k in ("NUMBA_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_k, "1")


def factorization(K, repeats):
    """(median seconds, factor entries, GFlop) of the float32 Cholesky of K's symmetric part."""
    from beamfem.linsolve import make_solver
    s = make_solver("auto", symmetric="refine", single=True)
    b = s._backend(0)
    if not b.name.startswith("pardiso"):
        raise SystemExit(f"the first backend is {b.name}: this benchmark reads PARDISO's statistics")
    b._ps.iparm[17] = -1  # report the factor's entries and the factorization's MFlop
    b._ps.iparm[18] = -1
    s.factorize(K)
    times = []
    for _ in range(repeats):
        t = time.process_time()
        s.factorize(K)
        times.append(time.process_time() - t)
    return float(np.median(times)), int(b._ps.iparm[17]), float(b._ps.iparm[18]) / 1e3


def first_update(net, problem, dt):
    """Residual norms and the largest rotations of the first Newton update (module docstring)."""
    from pipelines.assemble import stage_rng
    m = problem.model
    problem.set_noise(problem.noise.draw(stage_rng(net.scene.seed, 0, "assemble", net.step, 0)), dt)
    previous = m.state()
    R, K = problem._evaluate(previous, dt, True)
    problem.solver.factorize(K)
    du = problem.solver.solve(-R)
    rot = np.abs(du[problem.rotation_dofs])
    raw, over = float(rot.max()), int((rot > problem.settings.max_rotation).sum())
    du = problem._limit(du)
    m.apply_increment(du)
    R1, _ = problem._evaluate(previous, dt, False)
    fil, _ = m.evaluate(False)
    links, _ = net.crosslinks.evaluate(False)
    fe = np.linalg.norm(fil, axis=1)
    le = np.concatenate([np.linalg.norm(v, axis=1) for v in links]) if links else np.zeros(0)
    return {"R0": float(np.linalg.norm(R)), "R1": float(np.linalg.norm(R1)), "rot_raw": raw,
            "rot_capped": float(np.abs(du[problem.rotation_dofs]).max()),
            "over_cap": over,
            "fil_max": float(fe.max()), "fil_10": int((fe > 10).sum()), "n_fil": len(fe),
            "link_max": float(le.max(initial=0.0)), "link_10": int((le > 10).sum()), "n_link": len(le)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("assembled", type=Path)
    ap.add_argument("--repeats", type=int, default=4)
    a = ap.parse_args(argv)
    from beamfem import runtime
    runtime.configure()
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _late_network import load_problem
    from _side_by_side import commit, machine
    net, problem = load_problem(a.assembled)
    dt = net.scene.assemble["dt"]
    _, K = problem._evaluate(problem.model.state(), dt, True)
    sec, nnz_l, gflop = factorization(K, a.repeats)
    u = first_update(net, problem, dt)
    print(f"{a.assembled}: {machine()}; commit {commit()}; one thread\n")
    print("| DOFs | entries of K | entries of the factor | GFlop | CPU s per factorization | GFlop/s |")
    print("|---|---|---|---|---|---|")
    print(f"| {K.shape[0]} | {K.nnz:.3g} | {nnz_l:.3g} | {gflop:.1f} | {sec:.3f} | {gflop / sec:.1f} |\n")
    print("| ||R|| start, pN | largest rotation of du, rad (capped) | components above the cap | ||R|| after, pN "
          "| filament elements > 10 pN (largest) | crosslinks > 10 pN (largest) |")
    print("|---|---|---|---|---|---|")
    print(f"| {u['R0']:.3g} | {u['rot_raw']:.2f} ({u['rot_capped']:.2f}) | {u['over_cap']} | {u['R1']:.3g} | "
          f"{u['fil_10']} of {u['n_fil']} ({u['fil_max']:.1f}) | {u['link_10']} of {u['n_link']} ({u['link_max']:.1f}) |")


if __name__ == "__main__":
    main()
