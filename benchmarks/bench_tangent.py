"""Cost of the element and linker tangents: analytic (``tangent``, ``evaluate_links``) against the
complex-step references (``tangent_complex_step``, ``evaluate_links_reference``), and the breakdown
of one Newton iteration of a paper-scale Brownian step.

    python benchmarks/bench_tangent.py [--repeats 7] [--links 3000] [--seed 0] [--profile-only]

Paper-scale scene: 834 random straight 4 um filaments in a 10 um cube, 4 HSR elements each (3336
elements), F-actin section; ``--links`` crosslinks between nearby spots (< 0.2 um) of different
filaments, born stress-free; then every node is moved by ~0.01 um and every triad rotated by
~0.03 rad (all elements and linkers loaded).  All times are medians over ``--repeats`` runs in the
same process; the machine is shared, so read the in-run ratios.
"""
import argparse
import sys
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
from beamfem import runtime  # noqa: E402  (the CLI's runtime settings: docs/runtime.md)

runtime.configure()

import oracles  # noqa: E402  (the complex-step references)
from beamfem import _rotations as rot  # noqa: E402
from beamfem.assembly import apply_dirichlet  # noqa: E402
from beamfem.brownian import DragCoefficients, ViscousDrag  # noqa: E402
from beamfem.dynamics import BrownianProblem  # noqa: E402
from beamfem.elements import _hsr_kernels as hk  # noqa: E402
from beamfem.elements import _link_kernels as lk  # noqa: E402
from beamfem.elements.linker import Crosslinks, default_stiffness  # noqa: E402
from beamfem.model import BeamModel, Stiffness  # noqa: E402

ACTIN = Stiffness.from_material(E=1e9, G=1e9 / 2.6, A=1.9e-7, I2=2.85e-11, I3=2.85e-11, Ip=5.7e-11)


def paper_network(n_links, seed):
    rng = np.random.default_rng(seed)
    polys = []
    for _ in range(834):
        c = rng.uniform(0.0, 10.0, 3)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        polys.append(np.array([c - 2.0 * d, c + 2.0 * d]))
    m = BeamModel.from_polylines(polys, 4, ACTIN)
    # candidate spots: 16 per element
    xis = np.linspace(-0.95, 0.95, 16)
    pts, owner = [], []
    for e in range(m.elements.n):
        x, q1, q2, q3 = hk.gather(m.node_r, m.node_t, m.node_q, m.elements.nodes[e])
        for xi in xis:
            pts.append(hk.centreline(x, m.elements.l[e], hk.hermite(xi)))
            owner.append((e, xi))
    pts = np.array(pts)
    fil_of = np.repeat(np.arange(834), 4 * len(xis))
    tree = cKDTree(pts)
    cl = Crosslinks(m, default_stiffness())
    tries = 0
    while cl.n < n_links and tries < 50 * n_links:
        tries += 1
        i = int(rng.integers(len(pts)))
        near = [j for j in tree.query_ball_point(pts[i], 0.2) if fil_of[j] != fil_of[i]]
        if not near:
            continue
        j = near[int(rng.integers(len(near)))]
        if np.linalg.norm(pts[j] - pts[i]) < 1e-3:
            continue
        cl.add(owner[i], owner[j])
    b = m.node_boundary
    m.node_r[b] += 0.01 * rng.normal(size=(int(b.sum()), 3))
    for i in range(len(m.node_q)):
        m.node_q[i] = rot.quat_mul(rot.quat_from_rotvec(0.03 * rng.normal(size=3)), m.node_q[i])
    return m, cl


# the stand-ins of the mixed path's stresses (never read) that the serial linker loop takes
NO_STRESSES = (np.zeros((1, 3)), np.zeros((1, 3)), False)


@njit(cache=True)
def _loop_residual(node_r, node_t, node_q, nodes, l, jf, jm, g0, k0, cf, cm):
    s = 0.0
    for e in range(nodes.shape[0]):
        x, q1, q2, q3 = hk.gather(node_r, node_t, node_q, nodes[e])
        s += hk.residual(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])[0]
    return s


@njit(cache=True)
def _loop_tangent(node_r, node_t, node_q, nodes, l, jf, jm, g0, k0, cf, cm):
    s = 0.0
    for e in range(nodes.shape[0]):
        x, q1, q2, q3 = hk.gather(node_r, node_t, node_q, nodes[e])
        s += hk.tangent(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])[0, 0]
    return s


@njit(cache=True)
def _loop_tangent_cs(node_r, node_t, node_q, nodes, l, jf, jm, g0, k0, cf, cm):
    s = 0.0
    for e in range(nodes.shape[0]):
        x, q1, q2, q3 = hk.gather(node_r, node_t, node_q, nodes[e])
        s += oracles.tangent_complex_step(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])[0, 0]
    return s


@njit(cache=True)
def _loop_energy_arrays(node_r, node_t, node_q, nodes, l, jf, jm, g0, k0, cf, cm):
    s = 0.0
    for e in range(nodes.shape[0]):
        x, q1, q2, q3 = hk.gather(node_r, node_t, node_q, nodes[e])
        s += oracles.energy_parts(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])[0]
    return s


def _energies(el, node_r, node_t, node_q):
    return el.energies(node_r, node_t, node_q)[0, 0]


@njit(cache=True, parallel=True)
def _evaluate_old(node_r, node_t, node_q, nodes, l, jf, jm, g0, k0, cf, cm):
    """``_hsr_kernels._evaluate_parallel`` as it was: residual + complex-step tangent."""
    ne = nodes.shape[0]
    res = np.empty((ne, hk.NDOF))
    kt = np.empty((ne, hk.NDOF, hk.NDOF))
    for e in prange(ne):
        x, q1, q2, q3 = hk.gather(node_r, node_t, node_q, nodes[e])
        res[e] = hk.residual(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])
        kt[e] = oracles.tangent_complex_step(x, q1, q2, q3, l[e], jf[e], jm[e], g0[e], k0[e], cf[e], cm[e])
    return res, kt


def times(f, repeats):
    """Wall times (s) of ``repeats`` calls after a warm-up call."""
    f()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return np.array(ts)


def median_time(f, repeats):
    return float(np.median(times(f, repeats)))


def col_rel(K, Kref):
    n = np.linalg.norm(Kref, axis=0)
    ok = n > 0
    return float((np.linalg.norm(K - Kref, axis=0)[ok] / n[ok]).max())


def strong_states(rng, n):
    """Kernel arguments with |Psi_i| in [1.5, 2.9] rad, random reference strains (the tests' kind)."""
    out = []
    for _ in range(n):
        u = [v / np.linalg.norm(v) for v in rng.normal(size=(3, 3))]
        q3 = rot.quat_from_rotvec(rng.uniform(0.2, 3.0) * u[0])
        q1 = rot.quat_mul(q3, rot.quat_from_rotvec(rng.uniform(1.5, 2.9) * u[1]))
        q2 = rot.quat_mul(q3, rot.quat_from_rotvec(rng.uniform(1.5, 2.9) * u[2]))
        out.append((rng.uniform(-1, 1, 12), q1, q2, q3, rng.uniform(0.5, 1.5), rng.uniform(0.3, 0.8, 3),
                    rng.uniform(0.3, 0.8, 3), np.array([1.0, 0, 0]) + 0.2 * rng.normal(size=(3, 3)),
                    0.8 * rng.normal(size=(3, 3)), ACTIN.cf, ACTIN.cm))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--links", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--profile-only", action="store_true", help="only the Newton-iteration breakdown")
    a = ap.parse_args()
    m, cl = paper_network(a.links, a.seed)
    el = m.elements
    ne, nl = el.n, cl.n
    eargs = (m.node_r, m.node_t, m.node_q) + el.args()
    largs = cl._args()
    R = a.repeats
    numba.set_num_threads(1)
    if not a.profile_only:
        kernel_tables(m, cl, eargs, largs, R, a.seed)
    newton_profile(m, cl, R)


def kernel_tables(m, cl, eargs, largs, R, seed):
    el = m.elements
    ne, nl = el.n, cl.n
    # --- per element, 1 thread; the three loops interleaved so that load changes hit all alike --
    loops = {"res": _loop_residual, "cs": _loop_tangent_cs, "fast": _loop_tangent, "en_old": _loop_energy_arrays,
             "en": lambda r, t, q, *_: _energies(el, r, t, q)}
    ts = {k: [] for k in loops}
    for f in loops.values():
        f(*eargs)
    for _ in range(R):
        for k, f in loops.items():
            t0 = time.perf_counter()
            f(*eargs)
            ts[k].append((time.perf_counter() - t0) / ne)
    med = {k: float(np.median(v)) for k, v in ts.items()}
    mn = {k: float(np.min(v)) for k, v in ts.items()}
    t_res, t_cs, t_fast = med["res"], med["cs"], med["fast"]
    err_net = 0.0
    for e in range(0, ne, 7):
        x, q1, q2, q3 = hk.gather(m.node_r, m.node_t, m.node_q, el.nodes[e])
        ar = (x, q1, q2, q3, el.l[e], el.jf[e], el.jm[e], el.g0[e], el.k0[e], el.cf[e], el.cm[e])
        err_net = max(err_net, col_rel(hk.tangent(*ar), oracles.tangent_complex_step(*ar)))
    err_strong = max(col_rel(hk.tangent(*ar), oracles.tangent_complex_step(*ar))
                     for ar in strong_states(np.random.default_rng(1), 200))

    # --- per linker, 1 thread -----------------------------------------------------------------
    tl_res_old = median_time(lambda: oracles.evaluate_links_reference(*largs, False), R) / nl
    tl_res = median_time(lambda: lk._evaluate_links_loop.serial(*largs, False, *NO_STRESSES), R) / nl
    tl_old = median_time(lambda: oracles.evaluate_links_reference(*largs, True), max(3, R // 2)) / nl
    tl_new = median_time(lambda: lk._evaluate_links_loop.serial(*largs, True, *NO_STRESSES), R) / nl
    r_new, k_new = lk.evaluate_links(*largs, True)
    r_old, k_old = oracles.evaluate_links_reference(*largs, True)
    errl = max(col_rel(k_new[k], k_old[k]) for k in range(0, nl, 5))
    errl_res = float(np.abs(r_new - r_old).max() / np.abs(r_old).max())

    print(f"\nPaper-scale scene: {ne} HSR elements, {nl} linkers (seed {seed}); medians (and minima) of "
          f"{R} runs, 1 numba thread\n")
    print("| per element | median us | min us | / residual (medians) | / residual (minima) |")
    print("|---|---|---|---|---|")
    for k, name in (("res", "residual"), ("cs", "tangent, complex step (old)"), ("fast", "tangent, analytic (new)"),
                    ("en_old", "energy parts, small arrays (oracles.energy_parts)"),
                    ("en", "energy parts, `HSRElements.energies` (strains kernel + numpy)")):
        print(f"| {name} | {1e6 * med[k]:.2f} | {1e6 * mn[k]:.2f} | {med[k] / t_res:.1f} | {mn[k] / mn['res']:.1f} |")
    print(f"\nspeed-up of the element tangent: {t_cs / t_fast:.1f}x; max per-column relative difference "
          f"new vs complex step: {err_net:.1e} (network state), {err_strong:.1e} (200 states with "
          f"|Psi_i| 1.5-2.9 rad, random reference strains)\n")
    print("| per linker | time (us) |")
    print("|---|---|")
    print(f"| residual, old (evaluate_links_reference(False)) | {1e6 * tl_res_old:.2f} |")
    print(f"| residual, new (evaluate_links(False)) | {1e6 * tl_res:.2f} |")
    print(f"| residual + tangent, old (complex step) | {1e6 * tl_old:.2f} |")
    print(f"| residual + tangent, new (analytic) | {1e6 * tl_new:.2f} |")
    print(f"\nspeed-up of the linker residual + tangent: {tl_old / tl_new:.1f}x; residual {tl_res_old / tl_res:.1f}x; "
          f"max per-column relative difference of the 42x42 tangents {errl:.1e}, residual {errl_res:.1e}\n")

    # --- paper-scale evaluate, 1 and 2 threads ------------------------------------------------
    rows = []
    for th in (1, 2):
        numba.set_num_threads(th)
        rows.append((th,
                     median_time(lambda: m.evaluate(False), R),
                     median_time(lambda: _evaluate_old(*eargs), max(3, R // 2)),
                     median_time(lambda: m.evaluate(True), R),
                     median_time(lambda: cl.evaluate(False), R),
                     median_time(lambda: oracles.evaluate_links_reference(*largs, True), max(3, R // 2)),
                     median_time(lambda: cl.evaluate(True), R)))
    print("| numba threads | elements evaluate(False) ms | evaluate(True) old ms | evaluate(True) new ms "
          "| old/new | linkers evaluate(False) ms | linkers (True) old ms | linkers (True) new ms | old/new |")
    print("|---|---|---|---|---|---|---|---|---|")
    for th, ef, eo, en, lf, lo, ln in rows:
        print(f"| {th} | {1e3 * ef:.1f} | {1e3 * eo:.1f} | {1e3 * en:.1f} | {eo / en:.1f} | {1e3 * lf:.1f} "
              f"| {1e3 * lo:.1f} | {1e3 * ln:.1f} | {lo / ln:.1f} |")



def newton_profile(m, cl, R):
    """One Newton iteration of a Brownian step: where the time goes."""
    for th in (1, 2):
        numba.set_num_threads(th)
        c = DragCoefficients.cylinder(1e-3, (4 * 2.85e-11 / np.pi) ** 0.25, 1e4)
        prob = BrownianProblem(m, ViscousDrag(m, c), None, extra=[cl])
        prev = m.state()
        dt = 0.01
        R0, K = prob._evaluate(prev, dt, True)
        parts = {}
        parts["elements: residual + tangent"] = median_time(lambda: m.evaluate(True), R)
        parts["drag: residual + tangent"] = median_time(lambda: prob.drag.evaluate(prev, dt, True), R)
        parts["linkers: residual + tangent"] = median_time(lambda: cl.evaluate(True), R)
        res_e, kt_e = m.evaluate(True)
        dv, db = prob.drag.evaluate(prev, dt, True)
        (lv,), (lb,) = cl.evaluate(True)
        parts["assembly: CSR matrix"] = median_time(lambda: prob.assembler.matrix([kt_e] + db + [lb]), R)
        parts["assembly: vector"] = median_time(lambda: prob.assembler.vector([res_e] + dv + [lv]), R)

        def fact():
            A = K.copy()
            apply_dirichlet(A, R0.copy(), prob.masks, scale=float(np.abs(A.diagonal()).max()))
            prob.solver.factorize(A)
        parts["Dirichlet + factorize"] = median_time(fact, R)
        parts["solve"] = median_time(lambda: prob.solver.solve(-R0), R)
        parts["residual after the update (_evaluate(False): elements, drag, linkers, vector)"] = median_time(
            lambda: prob._evaluate(prev, dt, False), R)
        du = 1e-9 * np.ones(m.ndof)
        state = m.state()

        def upd():
            m.set_state(state)
            m.apply_increment(du)
        parts["apply_increment (+ state copy)"] = median_time(upd, R)
        m.set_state(state)
        total = sum(parts.values())
        print(f"\nOne Newton iteration (tangent, factorize, solve, update, residual), {m.elements.n} elements, "
              f"{cl.n} linkers, {m.ndof} DOFs, {th} numba thread(s), solver {prob.solver.name}: {1e3 * total:.0f} ms\n")
        print("| part | ms | share |")
        print("|---|---|---|")
        for k, v in parts.items():
            print(f"| {k} | {1e3 * v:.1f} | {100 * v / total:.0f} % |")
        sub = {"elements": lambda: m.evaluate(False), "drag": lambda: prob.drag.evaluate(prev, dt, False),
               "linkers": lambda: cl.evaluate(False)}
        print("\nof which the residual-only evaluations: " + ", ".join(
            f"{k} {1e3 * median_time(f, R):.1f} ms" for k, f in sub.items()))


if __name__ == "__main__":
    main()
