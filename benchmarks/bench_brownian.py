"""Brownian dynamics of one free filament: Newton work, sub-steps and wall time against the time step
and the spin-drag factor, and a statistical check of the equilibrium shape.

    python benchmarks/bench_brownian.py [--repeats 3] [--long-time 10] [--replicas 16] [--no-long]

Part 1 (cost).  A free 4 um F-actin filament (paper section, l_p = 7.05 um), 4 HSR elements,
eta = 1e-3 Pa s, kT = 4.0453e-3 pN um, 0.5 s of simulated time from straight, for dt in
(0.01, 0.005, 0.001) s and spin_factor in (1, 1e2, 1e4, 1e6) (gamma_rot multiplied by it; the
default is ``SPIN_FACTOR_DEFAULT``).  Every cell uses the same noise seed per base step count;
reported: Newton iterations, sub-steps (= base steps when nothing halves), the number of base
steps that needed a halving, the smallest sub-step, and wall time (median of ``--repeats`` runs,
``time.perf_counter``, and CPU time, ``time.process_time``, which a loaded machine does not
inflate; after a warm-up that compiles the kernels).

Part 2 (statistics).  <R^2> of the end-to-end distance against the wormlike-chain value
2 l_p L [1 - (l_p/L)(1 - exp(-L/l_p))] = 13.36 um^2, from ``--replicas`` independent filaments
(far apart in one model) run for ``--long-time`` s each after 1.5 s of equilibration, at the
default spin factor.  Standard error from the scatter of the replica means.  Implicit Euler
under-samples fast bending modes (variance x 2/(2 + k dt)), so <R^2> is expected above 13.36 at
large dt; the column "IE estimate" rescales the equilibrium deficit L^2 - 13.36 by the
small-deflection ratio sum_m w_m 2/(2 + k_m dt) / sum_m w_m over the free-free eigenmodes
(w_m their share of L^2 - R^2), an approximation (the deficit is non-linear at L/l_p = 0.57).
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from beamfem import runtime  # noqa: E402  (the CLI's runtime settings: docs/runtime.md)

runtime.configure()

from beamfem.brownian import SPIN_FACTOR_DEFAULT, DragCoefficients, ThermalNoise, ViscousDrag  # noqa: E402
from beamfem.dynamics import BrownianProblem  # noqa: E402
from beamfem.linsolve import SuperLUSolver  # noqa: E402
from beamfem.model import BeamModel, Stiffness  # noqa: E402

KT = 4.0453e-3
ETA = 1e-3
I_ACTIN = 2.85e-11
EI = 1e9 * I_ACTIN
LP = EI / KT
RADIUS = (4 * I_ACTIN / np.pi) ** 0.25
L = 4.0
N_EL = 4
R2_WLC = 2 * LP * L * (1 - (LP / L) * (1 - np.exp(-L / LP)))


def make(n_rep, spin_factor):
    polys = [np.array([[0.0, 10.0 * k, 0.0], [L, 10.0 * k, 0.0]]) for k in range(n_rep)]
    st = Stiffness.from_material(E=1e9, G=1e9 / 2.6, A=1.9e-7, I2=I_ACTIN, I3=I_ACTIN, Ip=5.7e-11)
    m = BeamModel.from_polylines(polys, N_EL, st)
    c = DragCoefficients.cylinder(ETA, RADIUS, spin_factor=spin_factor)
    noise = ThermalNoise(m, c, KT)
    return m, noise, BrownianProblem(m, ViscousDrag(m, c), noise, solver=SuperLUSolver())


def end_to_end_sq(m):
    first = [m.elements.nodes[f.elements[0], 0] for f in m.filaments]
    last = [m.elements.nodes[f.elements[-1], 1] for f in m.filaments]
    return np.sum((m.node_r[last] - m.node_r[first]) ** 2, axis=1)


def run(dt, spin_factor, t_end, seed=0):
    m, noise, p = make(1, spin_factor)
    rng = np.random.default_rng(seed)
    n = int(round(t_end / dt))
    iters = subs = halved = 0
    min_dt = dt
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(n):
        info = p.advance(dt, noise.draw(rng), time=k * dt)
        iters += info["iterations"]
        subs += info["substeps"]
        halved += info["substeps"] > 1
        min_dt = min(min_dt, info["min_dt"])
    return {"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0, "iters": iters, "subs": subs, "steps": n,
            "halved": halved, "min_dt": min_dt, "R2": float(end_to_end_sq(m)[0])}


def ie_estimate(dt, gamma_perp):
    """Small-deflection estimate of <R^2> under implicit Euler (see the module docstring)."""
    from test_brownian import free_free_modes
    modes, s, ds = free_free_modes(L)
    # per plane L^2 - R^2 ~ L int theta^2 - (int theta)^2, theta = y' = sum_m b_m Y_m'
    num = tot = 0.0
    for b, Yp in modes:
        w = 2 * L * KT / (EI * b ** 4) * (np.sum(ds * Yp ** 2) - np.sum(ds * Yp) ** 2 / L)
        f = 2 / (2 + EI * b ** 4 / gamma_perp * dt)
        num += w * f
        tot += w
    den = L ** 3 / (3 * LP)          # all modes: 2 L sum_n 1/(l_p q_n^2)
    num += (den - tot) * f           # modes beyond the last, at its sampling factor (upper bound)
    return L ** 2 - (L ** 2 - R2_WLC) * num / den


def long_run(dt, n_rep, t_long, t_eq=1.5, seed=1):
    m, noise, p = make(n_rep, SPIN_FACTOR_DEFAULT)
    rng = np.random.default_rng(seed)
    t0 = time.process_time()
    for _ in range(int(round(t_eq / dt))):
        p.advance(dt, noise.draw(rng))
    acc = np.zeros(n_rep)
    n = int(round(t_long / dt))
    for _ in range(n):
        p.advance(dt, noise.draw(rng))
        acc += end_to_end_sq(m)
    per = acc / n
    return per.mean(), per.std(ddof=1) / np.sqrt(n_rep), time.process_time() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=0.5)
    ap.add_argument("--long-time", type=float, default=10.0)
    ap.add_argument("--replicas", type=int, default=16)
    ap.add_argument("--no-long", action="store_true")
    a = ap.parse_args()

    run(0.01, SPIN_FACTOR_DEFAULT, 0.05)       # warm-up: compile / load the numba kernels
    print(f"Free filament L = {L} um, {N_EL} elements, {a.t_end} s simulated; wall time median of {a.repeats}")
    print(f"{'dt (s)':>8} {'spin':>6} {'steps':>6} {'Newton it':>9} {'it/step':>7} {'sub-steps':>9} "
          f"{'halved':>6} {'min dt':>9} {'wall (s)':>8} {'CPU (s)':>8} {'ms/step':>7}")
    for dt in (0.01, 0.005, 0.001):
        for spin in (1.0, 1e2, 1e4, 1e6):
            res = [run(dt, spin, a.t_end) for _ in range(a.repeats)]
            r = res[0]
            wall = statistics.median(x["wall"] for x in res)
            cpu = statistics.median(x["cpu"] for x in res)
            tag = "*" if spin == SPIN_FACTOR_DEFAULT else " "
            print(f"{dt:8g} {spin:6.0e}{tag}{r['steps']:6d} {r['iters']:9d} {r['iters'] / r['steps']:7.2f} "
                  f"{r['subs']:9d} {r['halved']:6d} {r['min_dt']:9.2e} {wall:8.3f} {cpu:8.3f} {1e3 * cpu / r['steps']:7.2f}",
                  flush=True)
    print("(* default spin factor; identical noise in every cell of one dt; ms/step from CPU time)")
    if a.no_long:
        return
    gperp = 4 * np.pi * ETA
    print(f"\n<R^2> of {a.replicas} free filaments, {a.long_time} s each after 1.5 s equilibration "
          f"(spin factor {SPIN_FACTOR_DEFAULT:g}); WLC equilibrium {R2_WLC:.3f} um^2")
    print(f"{'dt (s)':>8} {'<R^2> (um^2)':>13} {'SE':>6} {'(-13.36)/SE':>11} {'IE estimate':>11} {'CPU (s)':>8}")
    for dt in (0.01, 0.005):
        mean, se, wall = long_run(dt, a.replicas, a.long_time)
        print(f"{dt:8g} {mean:13.3f} {se:6.3f} {(mean - R2_WLC) / se:11.2f} {ie_estimate(dt, gperp):11.3f} {wall:8.1f}",
              flush=True)


if __name__ == "__main__":
    main()
