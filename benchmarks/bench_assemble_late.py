"""The late, expensive phase of a paper-scale assembly: N more steps from a finished one, per variant.

    python benchmarks/bench_assemble_late.py runs/paper/r000/assembled.h5 [--steps 10]
           [--variants t1,t2] [--repeats 1] [--history]

The assembled network (~2900 crosslinks at paper scale, where a Newton iteration costs most) is
relabelled as a partial checkpoint and the assembly continued for ``--steps`` steps of the same
scene (thermal noise, linker kinetics, the stored random streams keyed by step) in a scratch
directory, once per variant, each in its own process (thread counts are process-wide).  Variants:

* ``lu1`` / ``lu2``: LU of the tangent (PARDISO, ``make_solver("auto")``), 1 or 2 numba / MKL /
  OpenMP threads (1: the campaign's workers; 2: one assembly using both cores);
* ``sym1`` / ``sym2``: Cholesky (else LDL^T) of the tangent's symmetric part with iterative
  refinement against the tangent (``make_solver("auto", symmetric="refine")``);
* ``sym1r`` / ``sym2r``: the same, and after a Newton solve's first iteration the previous
  factors are refined against the new tangent before it is factored
  (``NewtonSettings.reuse_factorization``);
* a trailing ``o`` (``sym1o``, ``sym2o``, ``lu1o``): ordinary Newton instead of the
  mixed-integration-point Newton (``StepSettings.mixed``, ``beamfem.mixed``), the default of
  every other variant; ``sym1m3`` / ``sym1mall``: mixed for 3 updates per solve / throughout
  (the default: 4, ``beamfem.mixed.ITERATIONS``);
* Newton tolerances after ``+``: ``sym1rs+e`` / ``+ne`` sets ``NewtonSettings.estimate_increment``
  on / off; ``+tr6`` sets ``tol_res`` to 1e-6 (``sym1rs+e+tr6``); ``+mr0.5`` sets
  ``StepSettings.max_rotation`` to 0.5 rad; ``+rb0.3`` ``NewtonSettings.reuse_below`` to 0.3;
  ``+ti5`` ``NewtonSettings.tol_inc`` to 1e-5 um / rad; ``+pord`` PARDISO's own METIS ordering
  (``beamfem.linsolve.pardiso._node_order`` switched off) instead of the compressed graph's;
  unmarked, the scene's and the defaults.

Printed per variant: wall and CPU seconds per step, Newton iterations per step, the share of the
wall time in the sparse factorizations (``CheckedSolver.factorize``, timed in the child), and
whether the end state equals the first variant's (bit for bit, or the max position difference).
With ``--history``, on stderr: PARDISO's time per phase (analysis, factorization, solve) and the
residual norm of every iterate of every Newton solve, against its target.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# name: (threads, symmetric mode of make_solver, reuse_factorization, mixed-integration-point Newton)
VARIANTS = {"lu1": (1, False, False, True), "lu2": (2, False, False, True), "sym1": (1, "refine", False, True),
            "sym2": (2, "refine", False, True), "sym1r": (1, "refine", True, True), "sym2r": (2, "refine", True, True),
            "sym1o": (1, "refine", False, False), "sym2o": (2, "refine", False, False),
            "lu1o": (1, False, False, False), "sym1m3": (1, "refine", False, 3), "sym1mall": (1, "refine", False, None),
            # s: the single-precision Cholesky first (make_solver(..., single=True))
            "sym1rs": (1, "refine", True, True), "sym2rs": (2, "refine", True, True)}


def _base(variant):
    return variant.split("+")[0]


def _flags(variant):
    """(NewtonSettings, StepSettings, CheckedSolver) overrides from a variant's ``+`` suffixes
    (module docstring)."""
    newton, step, solver = {}, {}, {}
    for flag in variant.split("+")[1:]:
        if flag == "pord":
            solver["ordering"] = "pardiso"
        elif flag.startswith("rb"):
            newton["reuse_below"] = float(flag[2:])
        elif flag.startswith("ti"):
            newton["tol_inc"] = 10.0 ** -int(flag[2:])
        elif flag in ("e", "ne"):
            newton["estimate_increment"] = flag == "e"
        elif flag.startswith("tr"):
            newton["tol_res"] = 10.0 ** -int(flag[2:])
        elif flag.startswith("mr"):
            step["max_rotation"] = float(flag[2:])
        else:
            raise SystemExit(f"unknown variant flag {flag!r} in {variant!r}")
    return newton, step, solver


def child(src, steps, out_json, variant):
    """Runs in the variant's process: continue the assembly, time it, dump JSON."""
    sys.path.insert(0, str(ROOT))
    from beamfem import runtime  # first: the runtime settings precede numpy's import
    runtime.configure()
    import h5py
    import numpy as np
    import yaml
    from beamfem import linsolve
    from pipelines import checkpoint
    from pipelines.assemble import PARTIAL, assemble
    from pipelines.config import loads_yaml

    fact = {"n": 0, "s": 0.0}
    orig = linsolve.CheckedSolver.factorize

    def timed(self, A, reuse=False):
        t = time.perf_counter()
        try:
            return orig(self, A, reuse=reuse)
        finally:
            fact["n"] += 1
            fact["s"] += time.perf_counter() - t

    linsolve.CheckedSolver.factorize = timed
    import pipelines.assemble as pa
    mode, reuse, mixed = VARIANTS[_base(variant)][1:]
    from beamfem.dynamics import StepSettings
    from beamfem.newton import NewtonSettings
    newton_flags, step_flags, solver_flags = _flags(variant)
    pa.NewtonSettings = lambda **kw: NewtonSettings(**{**kw, "reuse_factorization": reuse, **newton_flags})
    pa.StepSettings = lambda **kw: StepSettings(**{**kw, "mixed": mixed is not False, **step_flags})
    if mixed is not True and mixed is not False:  # an int or None: mixed updates per solve
        from beamfem import mixed as bm
        bm.ITERATIONS = mixed
        init = bm.MixedStresses.__init__
        bm.MixedStresses.__init__ = lambda self, model, parts, patience=bm.PATIENCE, iterations=None: init(
            self, model, parts, patience, mixed)
    if solver_flags.get("ordering") == "pardiso":  # PARDISO's own METIS for the analyses
        linsolve.pardiso._node_order = lambda A: None
    made = []

    def make(kind="auto", **kw):
        made.append(linsolve.make_solver(kind, symmetric=mode, single=_base(variant).endswith("s")))
        return made[-1]

    pa.make_solver = make
    served = {}
    orig_solve = linsolve.CheckedSolver.solve

    def solve(self, b, rtol=None):
        x = orig_solve(self, b, rtol)
        served[self.name] = served.get(self.name, 0) + 1
        return x

    linsolve.CheckedSolver.solve = solve
    phases = {}  # PARDISO phase -> [calls, seconds] (11 analysis, 22 factorization, 33 solve)
    orig_pardiso = linsolve.pardiso.PardisoSolver._pardiso

    def pardiso_timed(self, phase, M, b):
        t = time.perf_counter()
        try:
            return orig_pardiso(self, phase, M, b)
        finally:
            c = phases.setdefault(str(phase), [0, 0.0])
            c[0] += 1
            c[1] += time.perf_counter() - t

    linsolve.pardiso.PardisoSolver._pardiso = pardiso_timed
    histories = []  # per Newton solve: [target, ||R|| of every iterate]
    from beamfem.newton import observe

    def record(it, rn, target):
        if it == 0:
            histories.append([target])
        histories[-1].append(rn)
    attrs, _ = checkpoint.read(src, "assemble")
    cfg = loads_yaml(attrs["config_yaml"])
    step0 = int(attrs["step"])
    cfg["assemble"] = {**cfg["assemble"], "time": (step0 + steps) * cfg["assemble"]["dt"],
                       "checkpoint_every": 10 ** 6}
    with tempfile.TemporaryDirectory() as tmp:
        part = Path(tmp) / PARTIAL
        shutil.copy(src, part)
        with h5py.File(part, "r+") as f:
            f.attrs["stage"] = "assemble-partial"
            # the partial file's scene is the continued one (a longer assembly.time): the stage
            # refuses to resume a partial checkpoint of another scene
            f.attrs["config_yaml"] = yaml.safe_dump(checkpoint._plain(cfg), sort_keys=False)
            for k in ("newton_iterations", "substeps", "wall_time_s", "cpu_time_s"):
                if k in f.attrs:
                    del f.attrs[k]
        w0, c0 = time.perf_counter(), time.process_time()
        with observe(record):
            out = assemble(cfg, tmp, realization=int(attrs.get("realization", 0)), progress=False)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        a, g = checkpoint.read(out, "assemble")
        pos = np.asarray(g["filaments"]["node_position"])
        np.save(out_json.with_suffix(".npy"), pos)
        res = {"wall_s": wall, "cpu_s": cpu, "steps": steps, "newton": int(a["newton_iterations"]),
               "factorizations": fact["n"], "factorize_s": fact["s"], "crosslinks": int(len(g["crosslinks"]["s"])),
               "threads": int(os.environ.get("NUMBA_NUM_THREADS", "0")),
               "fallbacks": sum(m.fallbacks for m in made), "refinements": sum(m.refinements for m in made),
               "reuses": sum(m.reuses for m in made), "stale_failures": sum(m.stale_failures for m in made),
               "served": served, "pardiso_phases": phases, "histories": histories}
    out_json.write_text(json.dumps(res))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("assembled", type=Path)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--variants", default="lu1,sym1")
    ap.add_argument("--repeats", type=int, default=1, help="runs per variant, interleaved (medians reported)")
    ap.add_argument("--history", action="store_true",
                    help="also print PARDISO's phase times and every Newton solve's residual norms (first run of each variant)")
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args.assembled, args.steps, Path(args.child[1]), args.child[0])
    import numpy as np
    variants = args.variants.split(",")
    runs = {v: [] for v in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeats):
            for v in variants:
                n = VARIANTS[_base(v)][0]
                env = {**os.environ, **{k: str(n) for k in ("NUMBA_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")}}
                js = Path(tmp) / f"{v}_{rep}.json"
                subprocess.run([sys.executable, __file__, str(args.assembled), "--steps", str(args.steps),
                                "--child", v, str(js)], env=env, check=True)
                r = json.loads(js.read_text())
                r["pos"] = np.load(js.with_suffix(".npy"))
                runs[v].append(r)
                print(f"  {v} run {rep + 1}: {r['wall_s']:.1f} s wall", file=sys.stderr, flush=True)
        ref = runs[variants[0]][0]["pos"]
        print(f"\n{args.steps} steps continuing {args.assembled}, medians of {args.repeats}:\n")
        print("| variant | threads | wall s / step | CPU s / step | Newton its / step | factorizations: share of wall | "
              "wall ratio to first | crosslinks | end state vs first |")
        print("|---|---|---|---|---|---|---|---|---|")
        w_first = None
        for v in variants:
            rs = runs[v]
            w = float(np.median([r["wall_s"] for r in rs]))
            c = float(np.median([r["cpu_s"] for r in rs]))
            fs = float(np.median([r["factorize_s"] / r["wall_s"] for r in rs]))
            w_first = w if w_first is None else w_first
            d = float(np.nanmax(np.abs(rs[0]["pos"] - ref)))
            same = "identical" if d == 0 else f"max |dr| {d:.1e} um"
            r0 = rs[0]
            print(f"  {v}: solves served by {r0['served']}, fallbacks {r0['fallbacks']}, "
                  f"refinement solves {r0['refinements']}, reused factors {r0['reuses']} "
                  f"(then factored anyway {r0['stale_failures']})", file=sys.stderr)
            if args.history:
                _print_history(v, r0)
            print(f"| {v} | {r0['threads']} | {w / r0['steps']:.2f} | {c / r0['steps']:.2f} | "
                  f"{r0['newton'] / r0['steps']:.1f} | {100 * fs:.0f} % | {w / w_first:.2f} | {r0['crosslinks']} | {same} |")



def _print_history(variant, run):
    """PARDISO's phases (calls, seconds, seconds per call) and the residual norms (pN) of every
    Newton solve of a run, its target first, on stderr (the table stays on stdout)."""
    names = {"11": "analysis", "22": "factorization", "33": "solve"}
    for ph, (n, sec) in sorted(run["pardiso_phases"].items()):
        print(f"  {variant}: PARDISO {names.get(ph, ph)}: {n} calls, {sec:.2f} s, {sec / max(n, 1):.4f} s each",
              file=sys.stderr)
    for h in run["histories"]:
        print(f"  {variant}: target {h[0]:.2e} pN: " + " ".join(f"{x:.1e}" for x in h[1:]), file=sys.stderr)


if __name__ == "__main__":
    main()
