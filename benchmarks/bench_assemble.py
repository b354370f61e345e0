"""Assembly: crosslink count, segment length and wall time, against dt and model variants.

    python benchmarks/bench_assemble.py [--box 5] [--time 1.5] [--variants base,dt005,sphere] [--jobs 2]
    python benchmarks/bench_assemble.py --paper runs/paper/r0 runs/paper/r1 ...   # summarize paper-scale runs
    python benchmarks/bench_assemble.py --profile [--repeats 9]   # paper-scale assembly/iteration costs
    python benchmarks/bench_assemble.py --history --time 0.3 [--tol-inc 1e-9]
           [--max-rotation 0.3] [--old-assembler] [--reuse-factors on|off] [--reuse-below 0.03]
                                                                   # Newton history, one sub-box run

``--profile``: the paper-scale scene of ``bench_tangent.py`` (834 filaments x 4 HSR elements, 3000
crosslinks, 47 538 DOFs), 1 numba thread: the CSR assembler (pattern build, ``matrix``,
``vector``) against the previous NumPy implementation (``tests/test_assembly.py``), interleaved,
and the parts of one Newton iteration.
Medians of wall and CPU (process) time.

A sub-box at the paper's density (filaments: 834 x 4 um per 1000 um^3; linkers 10 per um^3) is
assembled for ``--time`` seconds per variant; counts are scaled to the paper's 1000 um^3 for
comparison with 2998-3097 (the count is extensive).  Variants:

* ``base``: the defaults (dt = 0.01 s);  ``dt005`` / ``dt0025``: dt = 0.005 / 0.0025 s;
* ``sphere``: a free linker binds anywhere within (L + dL)/2 of a spot (not only in the 2 nm shell);
* ``sphere_dt02`` / ``sphere_dt005`` / ``sphere_dt0025`` / ``sphere_dt001``: that rule (the paper
  scenes') at dt = 0.02 / 0.005 / 0.0025 / 0.001 s.
"""
import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from beamfem import runtime  # noqa: E402  (the CLI's runtime settings: docs/runtime.md)

runtime.configure()

VARIANTS = {
    "base": {},
    "dt005": {"assemble": {"dt": 0.005}},
    "dt0025": {"assemble": {"dt": 0.0025}},
    "sphere": {"linkers": {"free_binding": "sphere"}},
    # tighter Newton tolerances than the scene's (tol_res 1e-5, tol_inc 1e-4)
    "sphere_tight": {"linkers": {"free_binding": "sphere"}, "assemble": {"tol_res": 1e-6, "tol_inc": 1e-6}},
}
for _dt in ("02", "005", "0025", "001"):  # the paper scenes' rule at other time steps
    VARIANTS[f"sphere_dt{_dt}"] = {"linkers": {"free_binding": "sphere"}, "assemble": {"dt": float("0." + _dt)}}


def scene(box, t_end, variant, seed):
    vol = box ** 3
    cfg = {"seed": seed, "box": [box] * 3,
           "filaments": {"count": int(round(834 * vol / 1000.0)), "length": 4.0, "elements": 4},
           "linkers": {"count": int(round(10.0 * vol))},
           "assemble": {"time": t_end, "dt": 0.01, "checkpoint_every": 1000}}
    for k, v in VARIANTS[variant].items():
        cfg[k] = {**cfg.get(k, {}), **v}
    return cfg


def segment_lengths(g):
    """Arc length between consecutive crosslink ends along each filament (um)."""
    fil = g["crosslinks"]["filament"].reshape(-1)
    s = g["crosslinks"]["s"].reshape(-1)
    out = []
    for f in np.unique(fil):
        ss = np.sort(s[fil == f])
        out += list(np.diff(ss))
    return np.array(out)


def summarize(path):
    from pipelines import checkpoint
    attrs, g = checkpoint.read(path, "assemble")
    seg = segment_lengths(g)
    vol = float(np.prod(g["box"]["edges"]))
    n = int(g["crosslinks"]["reference_length"].shape[0])
    return {"crosslinks": n, "per_1000um3": n * 1000.0 / vol,
            "mean_segment_um": float(seg.mean()) if len(seg) else float("nan"),
            "singly_bound": int((g["linkers"]["state"] == 1).sum()),
            "newton_iterations": int(attrs.get("newton_iterations", -1)), "substeps": int(attrs.get("substeps", -1))}


def run_variant(box, t_end, variant, seed):
    import os
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from pipelines.assemble import assemble
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        out = assemble(scene(box, t_end, variant, seed), d, 0, progress=False)
        wall = time.perf_counter() - t0
        return {"variant": variant, "seed": seed, "wall_s": wall, **summarize(out)}


def _end_state(path):
    """Node positions and tangents of an assembled checkpoint (NaN where a node has none)."""
    import h5py
    with h5py.File(path, "r") as f:
        return {"r": f["filaments/node_position"][...], "t": f["filaments/node_tangent"][...]}


def history(a):
    """One sub-box assembly (``--box``, ``--time``, variant sphere, seed 1) with modified Newton
    settings; records ||R|| and ||du||_inf after every update of every step."""
    import os
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    import beamfem.dynamics as dyn
    import pipelines.assemble as pa
    if a.old_assembler:  # the NumPy reference assembler (np.bincount of the concatenated blocks)
        import scipy.sparse as sp
        sys.path.insert(0, str(ROOT / "tests"))
        from test_assembly import ReferenceAssembler

        class OldAssembler(ReferenceAssembler):
            def matrix(self, blocks):
                return sp.csr_matrix((ReferenceAssembler.matrix(self, blocks), self.indices, self.indptr),
                                     shape=(self.ndof, self.ndof))

            def dirichlet_masks(self, fixed):
                fixed = np.asarray(fixed, bool)
                return fixed[self.row_of_entry] | fixed[self.indices], self.diag_pos[fixed], np.nonzero(fixed)[0]
        dyn.Assembler = OldAssembler
    hist, orig, problems = [], pa.brownian_problem, []

    def problem(net, temperature_on=True, solver=None):
        p = orig(net, temperature_on, solver)
        ns = p.settings.newton
        if a.tol_inc is not None:
            ns.tol_inc = a.tol_inc
        if a.tol_res is not None:
            ns.tol_res = a.tol_res
        if a.estimate_increment is not None:
            ns.estimate_increment = a.estimate_increment == "on"
        if a.reuse_factors is not None:
            ns.reuse_factorization = a.reuse_factors == "on"
        if a.reuse_below is not None:
            ns.reuse_below = a.reuse_below
        p.settings.max_rotation = a.max_rotation
        p.settings.mixed = not a.ordinary
        p.mixed.iterations = a.mixed_iterations
        problems.append(p)
        ev0, ap0, step0 = p._evaluate, p.model.apply_increment, p.step

        def step(dt):
            rec = {"dt": dt, "R": [], "inc": [], "tangents": 0, "crosslinks": p.extra[0].n}

            def ev(previous, dt_, tangent):
                R, K = ev0(previous, dt_, tangent)
                rec["tangents"] += bool(tangent)
                if not tangent:
                    rec["R"].append(float(np.linalg.norm(R)))
                return R, K

            def ap(du):
                rec["inc"].append(float(np.abs(du).max()))
                return ap0(du)
            p._evaluate, p.model.apply_increment = ev, ap
            try:
                if a.krylov:
                    return krylov_step(p, dt, rec, a)
                if a.predict == 0:
                    return step0(dt)
                return predicted_step(p, dt, a.predict, rec)
            finally:
                p._evaluate, p.model.apply_increment = ev0, ap0
                rec["target"] = ns.tol_res * max(float(np.linalg.norm(p.noise_force)), dyn._force_scale(p.model))
                hist.append(rec)
        p.step = step
        return p
    pa.brownian_problem = problem
    global predicted_step, krylov_step
    predicted_step, krylov_step = _predicted_step, _krylov_step
    with tempfile.TemporaryDirectory() as d:
        w0, c0 = time.perf_counter(), time.process_time()
        out = pa.assemble(scene(a.box, a.time, "sphere", 1), d, 0, progress=False)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        s = summarize(out)
        if a.save_state:  # node positions and tangents at the end, to compare variants
            np.savez(a.save_state, **_end_state(out))
        if a.compare_state:
            ref, now = np.load(a.compare_state), _end_state(out)
            dr, dt_ = (float(np.nanmax(np.abs(now[k] - ref[k]))) for k in ("r", "t"))
            print(f"end state against {a.compare_state}: max |dr| {dr:.2e} um, max |dt| {dt_:.2e}")
    h = hist[0]
    print("first step: ||R|| / target after each update: " + " ".join(f"{x / h['target']:.1e}" for x in h["R"]))
    print("            ||du||_inf of each update:         " + " ".join(f"{x:.1e}" for x in h["inc"]))
    print("Newton its per try: " + " ".join(str(r["tangents"] - len(r.get("pred", []))) for r in hist))
    late = hist[-10:]
    print("last 10 steps: crosslinks " + " ".join(str(r["crosslinks"]) for r in late)
          + "; Newton its " + " ".join(str(r["tangents"] - len(r.get("pred", []))) for r in late))
    if "pred" in late[-1]:
        print("last step predictor ||R|| / target: " + " ".join(f"{x / late[-1]['target']:.1e}" for x in late[-1]["pred"]))
        print("last step Newton ||R|| / target:    " + " ".join(f"{x / late[-1]['target']:.1e}" for x in late[-1]["R"][len(late[-1]['pred']):]))
    if "pred" in h:
        print("predictor:  ||R|| / target after each block update: " + " ".join(f"{x / h['target']:.1e}" for x in h["pred"]))
    if a.krylov:
        print("Newton-Krylov:", KRYLOV)
    print("mixed solves redone ordinary:", sum(p.mixed_restarts for p in problems))
    print("tangents evaluated:", sum(r["tangents"] for r in hist))
    reused = sum(getattr(p.solver, "reuses", 0) for p in problems)
    print(f"tangents served by earlier factors: {reused - sum(getattr(p.solver, 'stale_failures', 0) for p in problems)} "
          f"(tried {reused})")
    print("\n| Newton its | updates | tries | sub-steps | crosslinks | mean segment um | singly bound | CPU s | wall s |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(f"| {s['newton_iterations']} | {sum(len(r['inc']) for r in hist)} | {len(hist)} | {s['substeps']} | "
          f"{s['crosslinks']} | {s['mean_segment_um']:.3f} | {s['singly_bound']} | {cpu:.0f} | {wall:.0f} |")


def _filament_of_dof(model):
    fid = np.full(model.ndof, -1, np.int64)
    for f, fil in enumerate(model.filaments):
        fid[model.elements.dofs[fil.elements].ravel()] = f
    return fid


def _predicted_step(p, dt, n, rec):
    """A BD step whose Newton starts after ``n`` block-Jacobi Newton updates: each filament's
    diagonal block of the tangent (crosslink partners frozen) solved on its own."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    import beamfem.dynamics as dyn
    from beamfem.newton import System, newton
    previous = p.model.state()
    scale = max(float(np.linalg.norm(p.noise_force)), float(np.linalg.norm(p.external)), dyn._force_scale(p.model))
    length = 1.0 + float(np.abs(p.model.node_r[p.model.node_boundary]).max())
    fid = _filament_of_dof(p.model)
    rec.setdefault("pred", [])
    for _ in range(n):
        R, K = p._evaluate(previous, dt, True)
        Kc = K.tocoo()
        keep = fid[Kc.row] == fid[Kc.col]
        Kb = sp.csc_matrix((Kc.data[keep], (Kc.row[keep], Kc.col[keep])), shape=K.shape)
        du = -spla.splu(Kb).solve(R)
        du = p._limit(du)
        p.model.apply_increment(du)
        rec["pred"].append(float(np.linalg.norm(p._evaluate(previous, dt, False)[0])))
    evaluate = lambda tangent=True: p._evaluate(previous, dt, tangent)  # noqa: E731
    m = p.model
    return newton(System(evaluate, m.apply_increment, m.state, m.set_state, p.masks, p.solver, scale, length,
                         p._limit), p.settings.newton)


KRYLOV = {"factorizations": 0, "gmres": 0, "solves": 0}


def _krylov_step(p, dt, rec, a):
    """A BD step by inexact Newton-Krylov: GMRES on K du = -R preconditioned by the factors of an
    earlier tangent (kept across iterations and steps), to a forcing term eta_k (Eisenstat-Walker
    choice 2: 0.9 (||R_k|| / ||R_k-1||)^2, within [a.eta_min, a.eta_max]); K is factored afresh
    only when GMRES misses eta_k within ``a.krylov`` iterations."""
    import scipy.sparse.linalg as spla
    import beamfem.dynamics as dyn
    from beamfem.assembly import apply_dirichlet_scaled
    from beamfem.newton import NewtonFailure
    from beamfem.linsolve import make_solver
    ns = p.settings.newton
    previous = p.model.state()
    scale = max(float(np.linalg.norm(p.noise_force)), float(np.linalg.norm(p.external)), dyn._force_scale(p.model))
    target = ns.tol_res * scale
    fixed = p.masks[2]
    pre = getattr(p, "_pre", None)
    R, _ = p._evaluate(previous, dt, False)
    R[fixed] = 0.0
    inc, rprev = np.inf, None
    for it in range(ns.max_iter + 1):
        rn = float(np.linalg.norm(R))
        if not np.isfinite(rn):
            raise NewtonFailure("non-finite residual")
        if rn <= target and (it == 0 or inc <= ns.tol_inc):
            return it
        if it == ns.max_iter:
            raise NewtonFailure(f"no convergence (residual {rn:.3e}, target {target:.3e})")
        _, K = p._evaluate(previous, dt, True)
        apply_dirichlet_scaled(K, R.copy(), p.masks)
        eta = a.eta_max if rprev is None else min(a.eta_max, max(a.eta_min, 0.9 * (rn / rprev) ** 2))
        eta = max(eta, 0.5 * target / rn)  # no need to solve below the nonlinear tolerance
        du = None
        if pre is not None:
            back = pre._backend(pre._level)
            M = spla.LinearOperator(K.shape, matvec=back.solve, dtype=float)
            n_it = [0]
            du, info = spla.gmres(K, -R, rtol=eta, atol=0.0, M=M, restart=a.krylov, maxiter=1,
                                  callback=lambda _: n_it.__setitem__(0, n_it[0] + 1), callback_type="pr_norm")
            KRYLOV["gmres"] += n_it[0]
            if info != 0 or np.linalg.norm(K @ du + R) > eta * rn:
                du = None
        if du is None:
            pre = p._pre = make_solver("auto", symmetric="refine")
            pre.factorize(K)
            KRYLOV["factorizations"] += 1
            du = pre.solve(-R)
        KRYLOV["solves"] += 1
        du = p._limit(du)
        p.model.apply_increment(du)
        rprev = rn
        R, _ = p._evaluate(previous, dt, False)
        R[fixed] = 0.0
        inc = float(np.abs(du).max())


def _timed(f, repeats):
    """Median wall and CPU (process) ms of ``f()`` over ``repeats`` calls."""
    w, c = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        f()
        w.append(time.perf_counter() - w0)
        c.append(time.process_time() - c0)
    return 1e3 * float(np.median(w)), 1e3 * float(np.median(c))


def profile(repeats):
    import os
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.path.insert(0, str(ROOT / "tests"))
    from bench_tangent import paper_network
    from test_assembly import ReferenceAssembler

    from beamfem.assembly import Assembler, apply_dirichlet
    from beamfem.brownian import DragCoefficients, ViscousDrag
    from beamfem.dynamics import BrownianProblem
    m, cl = paper_network(3000, 0)
    c = DragCoefficients.cylinder(1e-3, (4 * 2.85e-11 / np.pi) ** 0.25, 1e4)
    prob = BrownianProblem(m, ViscousDrag(m, c), None, extra=[cl])
    prev, dt = m.state(), 0.01
    res_e, kt_e = m.evaluate(True)
    dv, db = prob.drag.evaluate(prev, dt, True)
    (lv,), (lb,) = cl.evaluate(True)
    blocks, vecs = [kt_e] + db + [lb], [res_e] + dv + [lv]
    maps = [m.elements.dofs] + prob.drag.dofmaps + list(cl.dofmaps)
    new, old = Assembler(m.ndof, maps), ReferenceAssembler(m.ndof, maps)
    assert np.array_equal(new.matrix(blocks).data, old.matrix(blocks))
    rows = {}
    for name, fo, fn in [("pattern (constructor)", lambda: ReferenceAssembler(m.ndof, maps), lambda: Assembler(m.ndof, maps)),
                         ("matrix", lambda: old.matrix(blocks), lambda: new.matrix(blocks)),
                         ("vector", lambda: old.vector(vecs), lambda: new.vector(vecs))]:
        t = {"old": [], "new": []}
        for _ in range(repeats):  # interleaved: the load hits both alike
            t["old"].append(_timed(fo, 1))
            t["new"].append(_timed(fn, 1))
        rows[name] = {k: np.median(np.array(v), axis=0) for k, v in t.items()}
    print(f"\nCSR assembler, {m.ndof} DOFs, nnz {new.nnz}, {sum(b.size for b in blocks)} block entries, "
          f"1 thread, medians of {repeats} (wall / CPU ms)\n")
    print("| part | old wall | old CPU | new wall | new CPU | old/new (CPU) |")
    print("|---|---|---|---|---|---|")
    for k, r in rows.items():
        print(f"| {k} | {r['old'][0]:.1f} | {r['old'][1]:.1f} | {r['new'][0]:.1f} | {r['new'][1]:.1f} | "
              f"{r['old'][1] / max(r['new'][1], 1e-3):.0f} |")
    # one Newton iteration
    R0, K = prob._evaluate(prev, dt, True)
    parts = {}
    parts["tangent: elements, drag, linkers, vector, CSR matrix"] = _timed(lambda: prob._evaluate(prev, dt, True), repeats)

    def fact():
        A = K.copy()
        apply_dirichlet(A, R0.copy(), prob.masks, scale=float(np.abs(A.diagonal()).max()))
        prob.solver.factorize(A)
    parts["Dirichlet + factorize K"] = _timed(fact, repeats)
    parts["solve K"] = _timed(lambda: prob.solver.solve(-R0), repeats)
    parts["residual (_evaluate(False))"] = _timed(lambda: prob._evaluate(prev, dt, False), repeats)
    parts["rebuild (pattern, masks)"] = _timed(prob.rebuild, max(3, repeats // 3))
    print(f"\nOne Newton iteration at paper scale ({cl.n} crosslinks), solver {prob.solver.name}, "
          f"K: {m.ndof} unknowns / nnz {K.nnz}, medians of {repeats}\n")
    print("| part | wall ms | CPU ms |")
    print("|---|---|---|")
    for k, (w, cpu) in parts.items():
        print(f"| {k} | {w:.1f} | {cpu:.1f} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", action="store_true", help="paper-scale assembler and iteration costs")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--history", action="store_true", help="Newton history of one sub-box run (variant sphere)")
    ap.add_argument("--tol-inc", type=float, default=None)
    ap.add_argument("--tol-res", type=float, default=None, help="Newton residual tolerance (default: the scene's)")
    ap.add_argument("--save-state", help="--history: save the end state (npz) here")
    ap.add_argument("--compare-state", help="--history: print the end state's distance to this npz")
    ap.add_argument("--estimate-increment", choices=("on", "off"), default=None,
                    help="accept a passing residual when one solve with the last factors estimates the error "
                         "below tol_inc (default: the scene's)")
    ap.add_argument("--reuse-factors", choices=("on", "off"), default=None,
                    help="refine the previous factors against each new tangent of a solve (default: the scene's)")
    ap.add_argument("--reuse-below", type=float, default=None,
                    help="reuse factors only after an update that cut ||R|| to this fraction (default: the scene's)")
    ap.add_argument("--max-rotation", type=float, default=0.3)
    ap.add_argument("--old-assembler", action="store_true")
    ap.add_argument("--ordinary", action="store_true", help="ordinary Newton (default: mixed-integration-point)")
    ap.add_argument("--mixed-iterations", type=int, default=None, help="mixed updates per solve, then ordinary")
    ap.add_argument("--krylov", type=int, default=0, help="inexact Newton-Krylov: GMRES iterations per solve (0: off)")
    ap.add_argument("--eta-max", type=float, default=0.1)
    ap.add_argument("--eta-min", type=float, default=1e-4)
    ap.add_argument("--predict", type=int, default=0, help="block-Jacobi (per-filament) updates before each step's Newton")
    ap.add_argument("--box", type=float, default=5.0)
    ap.add_argument("--time", type=float, default=1.5)
    ap.add_argument("--variants", default="base,dt005,sphere")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--paper", nargs="*", help="run dirs of paper-scale assemblies to summarize")
    a = ap.parse_args()
    if a.profile:
        profile(a.repeats)
        return
    if a.history:
        history(a)
        return
    if a.paper:
        print("| run | crosslinks | mean segment (um) | singly bound | Newton iterations | sub-steps |")
        print("|---|---|---|---|---|---|")
        for d in a.paper:
            s = summarize(Path(d) / "assembled.h5")
            print(f"| {d} | {s['crosslinks']} | {s['mean_segment_um']:.3f} | {s['singly_bound']} | "
                  f"{s['newton_iterations']} | {s['substeps']} |")
        return
    jobs = [(v, seed) for v in a.variants.split(",") for seed in range(1, a.seeds + 1)]
    rows = Parallel(n_jobs=a.jobs)(delayed(run_variant)(a.box, a.time, v, s) for v, s in jobs)
    print(f"\nSub-box {a.box:g} um at paper density, {a.time:g} s of assembly "
          f"(counts scaled to 1000 um^3; paper: 2998-3097, mean segment 0.56 um)\n")
    print("| variant | seed | crosslinks | per 1000 um^3 | mean segment (um) | singly bound | Newton its | sub-steps | wall s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['seed']} | {r['crosslinks']} | {r['per_1000um3']:.0f} | {r['mean_segment_um']:.3f} "
              f"| {r['singly_bound']} | {r['newton_iterations']} | {r['substeps']} | {r['wall_s']:.0f} |")
    print("\n" + json.dumps(rows))


if __name__ == "__main__":
    main()
