"""Timing of the linker kinetics at paper scale, filaments frozen.

    python benchmarks/bench_linkers.py [--steps 150] [--seed 1] [--k-off 0] [--search cells|kdtree]

834 straight 4 um filaments (4 elements, 41 spots each -> 34194 spots), uniform positions and isotropic
orientations, unwrapped spot coordinates, 1e4 free linkers in a 10 um periodic box, dt = 0.01 s,
k_on = 1e5, k_off = 0. Times diffuse_free + follow_spots, binding_pass and unbinding_pass per step (wall; binding also CPU).
The first call includes numba JIT loading (cached after the first run).  ``--search kdtree`` puts
the test oracle ``tests/oracles.py: TreeSearch`` (scipy's periodic k-d tree) in place of the cell
list: the same events, for the side-by-side timing.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
from pipelines.network import linkers  # noqa: E402
from pipelines.network.linkers import (LinkerParams, binding_pass, diffuse_free, follow_spots,  # noqa: E402
                                       initial_linkers, make_spots, unbinding_pass)


def straight_network(n_fil, length, n_el, box, rng, spacing=0.1):
    """Spots, unwrapped spot positions and g1 (= tangent) of random straight filaments."""
    box = np.asarray(box, dtype=float)
    spots = make_spots(np.full(n_fil, length), np.arange(n_fil) * n_el, np.full(n_fil * n_el, length / n_el), spacing)
    x0 = rng.random((n_fil, 3)) * box
    t = rng.normal(size=(n_fil, 3))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    pos = x0[spots.filament] + spots.s[:, None] * t[spots.filament]
    return spots, pos, t[spots.filament].copy()


def run(n_steps=150, seed=1, n_fil=834, n_link=10_000, box=10.0, dt=0.01, k_off=0.0, verbose=True):
    rng = np.random.default_rng(seed)
    b = np.full(3, box)
    spots, pos, g1 = straight_network(n_fil, 4.0, 4, b, rng)
    params = LinkerParams(k_off=k_off)
    lk = initial_linkers(n_link, b, rng)
    t_move = t_bind = t_unbind = 0.0
    per_step = []
    cpu_bind = 0.0
    for step in range(n_steps):
        t0 = time.perf_counter()
        diffuse_free(lk, params.D, dt, b, rng)
        follow_spots(lk, pos, b)
        t1 = time.perf_counter()
        c1 = time.process_time()
        binding_pass(lk, spots, pos, g1, b, params, dt, rng)
        cpu_bind += time.process_time() - c1
        t2 = time.perf_counter()
        unbinding_pass(lk, params, dt, rng)
        t3 = time.perf_counter()
        t_move += t1 - t0
        t_bind += t2 - t1
        t_unbind += t3 - t2
        per_step.append(t2 - t1)
    c = lk.counts()
    res = {"spots": spots.n, "steps": n_steps, "move_ms": 1e3 * t_move / n_steps,
           "bind_ms": 1e3 * t_bind / n_steps, "bind_cpu_ms": 1e3 * cpu_bind / n_steps,
           "bind_ms_median": 1e3 * float(np.median(per_step)), "bind_ms_max": 1e3 * max(per_step),
           "unbind_ms": 1e3 * t_unbind / n_steps, "free": c[0], "single": c[1], "double": c[2]}
    if verbose:
        print(", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in res.items()))
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--k-off", type=float, default=0.0)
    ap.add_argument("--search", choices=("cells", "kdtree"), default="cells")
    a = ap.parse_args()
    if a.search == "kdtree":
        from oracles import TreeSearch
        linkers._CellGrid = TreeSearch
    run(a.steps, a.seed, k_off=a.k_off)
