"""Serial against parallel form of every threaded loop (``beamfem._parallel.Twins``) by loop size.

    python benchmarks/bench_parallel_threshold.py [--repeats 21] [--threads 2]

Inputs: the paper-scale stand-in network of ``bench_tangent.py`` (834 filaments of 4 elements,
3000 crosslinks, every node moved), its first n elements, linkers or nodes; spots at random
points of random elements.  For each loop and n, the median over ``--repeats`` calls of each form
(both forms called alternately in one process on ``--threads`` numba threads), their ratio, and
the form ``pick(n)`` takes (``*``: the threshold ``n_min`` of the loop).  The forms' outputs are
checked equal bit for bit.  The machine is shared: read the ratios, and the load average printed.
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "benchmarks")]

from beamfem import _drag_kernels as dk  # noqa: E402
from beamfem.elements import _hsr_kernels as hk  # noqa: E402
from beamfem.elements import _link_kernels as lk  # noqa: E402

SIZES = (64, 128, 256, 512, 1024, 2048, 3000)
SPOT_SIZES = (512, 1024, 2048, 4096, 8192, 16384)


def loops(m, cl, rng):
    """{name: (Twins, sizes, args(n) -> argument tuple)} of every threaded loop."""
    el = m.elements
    st = (m.node_r, m.node_t, m.node_q)
    rn = m.node_r + 1e-3 * rng.normal(size=m.node_r.shape)
    tn = m.node_t + 1e-3 * rng.normal(size=m.node_t.shape)
    qn = m.node_q + 1e-3 * rng.normal(size=m.node_q.shape)
    qn /= np.linalg.norm(qn, axis=1)[:, None]
    coef = rng.uniform(1e-4, 1e-3, m.node_q.shape[0])
    jd = np.ones((el.n, 4)) * 0.5
    z33, z3 = np.zeros((1, 3, 3)), np.zeros((1, 3))
    e_spot = rng.integers(0, el.n, max(SPOT_SIZES)).astype(np.int64)
    xi_spot = rng.uniform(-1, 1, max(SPOT_SIZES))

    def elems(n):
        return (*st, el.nodes[:n], el.l[:n], el.jf[:n], el.jm[:n])

    def links(n):
        return (*st, el.nodes, el.l, cl.elem[:n], cl.xi[:n], cl.Q[:n], cl.shift[:n], cl.L0[:n])
    cf, cm = cl.stiffness.cf, cl.stiffness.cm
    return {
        "hsr residual + tangent": (hk._evaluate_loop, SIZES, lambda n: (
            *elems(n), el.g0[:n], el.k0[:n], el.cf[:n], el.cm[:n], True, z33, z33, False)),
        "hsr strains": (hk._strains_loop, SIZES, lambda n: (*elems(n), np.empty((n, 3, 3)), np.empty((n, 3, 3)))),
        "links residual + tangent": (lk._evaluate_links_loop, SIZES, lambda n: (
            *links(n), cf, cm, True, z3, z3, False)),
        "links strains": (lk._link_strains_loop, SIZES, lambda n: (*links(n), np.empty((n, 3)), np.empty((n, 3)))),
        "spot states": (lk._spot_states_loop, SPOT_SIZES, lambda n: (
            *st, el.nodes, el.l, e_spot[:n], xi_spot[:n], np.empty((n, 3)), np.empty((n, 3)))),
        "translational drag + tangent": (dk._translational_loop, SIZES, lambda n: (
            m.node_r, m.node_t, rn, tn, el.nodes[:n], el.l[:n], jd[:n], 1.3e-3, 2.6e-3, 0.01, True,
            np.empty((n, 12)), np.empty((n, 12, 12)))),
        "rotational drag + tangent": (dk._rotational_loop, SIZES, lambda n: (
            m.node_q[:n], qn[:n], coef[:n], 0.01, True, np.empty((n, 3)), np.zeros((n, 3, 3)))),
    }


def outputs(res, args):
    """The arrays a call wrote: its return value, else its output arguments (the last two)."""
    return list(res) if res is not None else [np.array(a, copy=True) for a in args[-2:]]


def timed(f, args, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f(*args)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=21)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args(argv)
    numba.set_num_threads(a.threads)
    from bench_tangent import paper_network
    m, cl = paper_network(3000, 0)
    rng = np.random.default_rng(1)
    m.node_r[m.node_boundary] += 0.01 * rng.normal(size=(int(m.node_boundary.sum()), 3))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=ROOT).stdout.strip()
    print(f"commit {commit}, {a.threads} numba threads, load average at start {os.getloadavg()[0]:.2f}")
    print("| loop | n | serial us | parallel us | parallel / serial | pick(n) |")
    print("|---|---|---|---|---|---|")
    for name, (tw, sizes, args_of) in loops(m, cl, rng).items():
        for n in sizes:
            args = args_of(n)
            out_s = outputs(tw.serial(*args), args)  # also the compilation, untimed
            out_p = outputs(tw.parallel(*args), args)
            assert all(np.array_equal(x, y) for x, y in zip(out_s, out_p)), name
            ts = timed(tw.serial, args, a.repeats)
            tp = timed(tw.parallel, args, a.repeats)
            star = "*" if n == tw.n_min else ""
            form = "parallel" if tw.pick(n) is tw.parallel else "serial"
            print(f"| {name} | {n}{star} | {1e6 * ts:.1f} | {1e6 * tp:.1f} | {tp / ts:.2f} | {form} |", flush=True)
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
