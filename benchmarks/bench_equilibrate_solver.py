"""The static equilibration's linear solver, side by side: with and without the LU start after a
failed symmetric attempt (``beamfem.linsolve.checked.LU_AFTER_FAILURE``).

    python benchmarks/bench_equilibrate_solver.py RUN_DIR [--config configs/paper.yaml] [--variants lu_start,every_time]

Each variant equilibrates ``RUN_DIR/assembled.h5`` (the config's ``equilibrate`` section) into its
own scratch directory, in its own process with one numba/MKL thread, all variants at once (side by
side: compare CPU seconds).  Variants:

* ``lu_start`` (the library): after the symmetric path (Cholesky / LDL^T of (K + K^T)/2 refined
  against K, GMRES rescue) failed for a tangent, the next factorizations of the same Newton solve
  start at the LU;
* ``every_time``: every factorization starts at the symmetric path (the chain's order alone).

Prints a markdown table: CPU s, Newton iterations, solver fallbacks, LU starts, GMRES rescues,
the equilibrium's elastic energy and the largest node distance to the first variant's.
"""
import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = ("lu_start", "every_time")


def child(run_dir, config, variant, out_json):
    """One equilibration in this process: statistics to ``out_json``."""
    import time

    from beamfem import runtime
    runtime.configure()
    from beamfem.linsolve.checked import CheckedSolver
    from pipelines import equilibrate as eq
    from pipelines.config import load_yaml
    if variant == "every_time":
        CheckedSolver._first_backend = lambda self: 0
    made = []
    mechanics = eq.Mechanics

    def recorded(*a, **k):
        m = mechanics(*a, **k)
        made.append(m)
        return m
    eq.Mechanics = recorded
    c0 = time.process_time()
    out = eq.equilibrate(Path(run_dir), config=load_yaml(config), progress=False, force=True)
    cpu = time.process_time() - c0
    import h5py
    with h5py.File(out) as h:
        energy = float(h.attrs["elastic_energy_aJ"])
    stats = {k: sum(getattr(m.solver, k, 0) for m in made) for k in ("fallbacks", "lu_starts", "rescues")}
    stats.update(cpu_s=cpu, iterations=sum(m.counters.get("iterations", 0) for m in made), energy_aJ=energy,
                 file=str(out))
    Path(out_json).write_text(json.dumps(stats))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--config", default=str(ROOT / "configs" / "paper.yaml"))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--child", nargs=3, metavar=("RUN", "VARIANT", "JSON"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        return child(a.child[0], a.config, a.child[1], a.child[2])
    variants = a.variants.split(",")
    bad = [v for v in variants if v not in VARIANTS]
    if bad:
        sys.exit(f"unknown variant(s) {bad}; choose from {list(VARIANTS)}")
    src = a.run_dir / "assembled.h5"
    if not src.is_file():
        sys.exit(f"{src} does not exist: run netforce assemble first")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    with tempfile.TemporaryDirectory(dir=a.run_dir.parent) as tmp:
        procs = []
        for v in variants:
            d = Path(tmp) / v
            d.mkdir()
            shutil.copy(src, d / "assembled.h5")
            cmd = [sys.executable, __file__, str(d), "--config", a.config, "--child", str(d), v, str(d / "stats.json")]
            procs.append((v, d, subprocess.Popen(cmd, cwd=ROOT, env=env)))
        rows = {}
        for v, d, p in procs:
            if p.wait() != 0:
                sys.exit(f"variant {v} failed (exit {p.returncode})")
            rows[v] = json.loads((d / "stats.json").read_text())
        import h5py
        ref = None
        for v in variants:
            with h5py.File(rows[v]["file"]) as h:
                r = h["filaments"]["node_position"][()]
            rows[v]["distance_um"] = 0.0 if ref is None else float(np.nanmax(np.abs(r - ref)))
            ref = r if ref is None else ref
    cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next((ln.split(":", 1)[1].strip() for ln in cpu.splitlines() if ln.startswith("Model name")), platform.processor())
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    print(f"{model}, commit {commit}, {a.run_dir}, {Path(a.config).name}\n")
    print("| variant | CPU s | Newton iterations | fallbacks | LU starts | GMRES rescues | energy, aJ | max node distance, um |")
    print("|---|---|---|---|---|---|---|---|")
    for v in variants:
        r = rows[v]
        print(f"| {v} | {r['cpu_s']:.1f} | {r['iterations']} | {r['fallbacks']} | {r['lu_starts']} | {r['rescues']} | "
              f"{r['energy_aJ']:.6f} | {r['distance_um']:.2e} |")


if __name__ == "__main__":
    main()
