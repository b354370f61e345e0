"""Solver settings of a static pull, run time against answer: one pull per variant, side by side.

    python benchmarks/bench_pull_settings.py RUN_DIR --direction D [--variants legacy,legacy+est,legacy+single,legacy+reuse,base]
           [--levels 0.5,1,2,...] [--jobs 2]

Every variant pulls ``RUN_DIR/equilibrated.h5`` along D through the config's levels (or
``--levels``) in its own process with one numba/MKL thread; ``--jobs`` variants run at a time.
Variants (combine with ``+``, e.g. ``est+single+rtol``):

* ``base``: the Mechanics as the pull stage builds it (float32 factors, factor reuse, the
  estimated increment, relative pseudo-time steps);
* ``legacy``: every option below off (double factors, no reuse, the increment test by one more
  iteration) and the relaxation's steps converged to the end tolerance; the options below switch
  one back on (``legacy+single``), or, without ``legacy``, are the defaults anyway;
* ``est``: ``estimate_increment`` (an iterate whose residual passes is accepted when one solve with
  the last factors estimates its remaining error below the increment tolerance);
* ``single``: float32 Cholesky / LDL^T of the symmetric part, refined in double;
* ``reuse``: factors reused within a Newton solve (``reuse_factors``);
* ``absolute``: the hard levels' relaxation with every pseudo-time step converged to the end
  tolerance (``Mechanics.relax(step_rtol=None)``) instead of to ``STEP_RTOL`` of its start residual;
* ``all`` = ``est+single``.

Prints per variant: wall and CPU s, Newton iterations (attempted), tangents factored, the largest
relative difference of the load-point displacement along the force over all levels and of the
elastic energy at the last level against the first variant, and the worst relative force balance
|sum R_pinned + F| / F.
"""
import argparse
import functools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OPTIONS = {"est": {"estimate_increment": True}, "single": {"single": True}, "reuse": {"reuse_factors": True}}


def _parts(name):
    parts = set(name.split("+"))
    if "all" in parts:
        parts |= {"est", "single"}
    return parts - {"all", "base"}  # (``legacy`` stays: run_one reads it)


def run_one(a, name, out):
    from beamfem import runtime
    runtime.configure()
    from pipelines import pull_continuation as PC
    from pipelines import pull_setup as PS
    from pipelines.equilibrate import load_network
    from pipelines.mechanics import Mechanics

    parts = _parts(name)
    override = {"pull": {"levels": [float(x) for x in a.levels.split(",")]}} if a.levels else None
    net, _, _ = load_network(a.run_dir / "equilibrated.h5", "equilibrate", override)
    setup = PS.PullSetup(net)
    opts = {k: v for p in parts if p in OPTIONS for k, v in OPTIONS[p].items()}
    if "legacy" in parts:
        opts = {**{k: False for o in OPTIONS.values() for k in o}, **opts}
        parts.add("absolute")
    else:
        opts = {"single": True, "estimate_increment": True, "reuse_factors": setup.p["reuse_factors"], **opts}

    def mechanics():
        kept = (None, None) if setup.path is None else (setup.path.element_kept, setup.path.link_kept)
        mech = Mechanics(setup.net, setup.fixed, element_kept=kept[0], link_kept=kept[1],
                         mixed=setup.p["newton"] == "mixed",
                         **opts)
        if "absolute" in parts:
            mech.relax = functools.partial(mech.relax, step_rtol=None)
        counted.append(mech)
        return mech
    counted = []
    setup.mechanics = mechanics
    w0, c0 = time.perf_counter(), time.process_time()
    path = out.with_suffix(".h5")
    PC.run_pull(setup, a.direction, path, progress=False)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    from pipelines import checkpoint
    attrs, g = checkpoint.read(path, "pull")
    lv = g["levels"]
    v = np.asarray(attrs["force_direction"])
    F = lv["force_pN"]
    bal = np.abs(lv["reaction_sum"] + F[:, None] * v).max(axis=1) / F
    c = counted[-1].counters
    out.write_text(json.dumps({"name": name, "wall": wall, "cpu": cpu, "iterations": int(lv["iterations_attempted"].sum()),
                               "tangents": int(c.get("tangents", 0)), "uf": (lv["load_point_displacement"] @ v).tolist(),
                               "energy": lv["elastic_energy"].tolist(), "balance": float(bal.max()), "F": F.tolist()}))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--direction", default="+t")
    ap.add_argument("--variants", default="legacy,legacy+est,legacy+single,legacy+reuse,base")
    ap.add_argument("--levels", default=None, help="comma-separated force levels, pN (default: the config's)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--tmp", type=Path, default=Path("/tmp/bench_pull_settings"))
    a = ap.parse_args(argv)
    a.tmp.mkdir(parents=True, exist_ok=True)
    tag = f"{a.run_dir.name}_{a.direction}"
    if a.one:
        return run_one(a, a.one, a.tmp / f"{tag}_{a.one}.json")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    names = a.variants.split(",")
    args = [x for x in (argv if argv is not None else sys.argv[1:])]
    running = []
    for name in names:
        running.append(subprocess.Popen([sys.executable, __file__, *args, "--one", name], env=env))
        if len(running) >= a.jobs:
            running.pop(0).wait()
    for p in running:
        p.wait()
    import subprocess as _sp
    commit = _sp.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    cpu = next((l.split(":", 1)[1].strip() for l in _sp.run(["lscpu"], capture_output=True, text=True).stdout.splitlines()
                if l.startswith("Model name")), "?")
    print(f"\npull {a.direction} of {a.run_dir}; {cpu}; commit {commit}; 1 thread per variant, {a.jobs} at a time\n")
    print("| variant | wall s | CPU s | Newton its attempted | tangents | max rel. diff of u.f | rel. diff of energy at "
          "last level | force balance |")
    print("|---|---|---|---|---|---|---|---|")
    ref = None
    for name in names:
        f = a.tmp / f"{tag}_{name}.json"
        if not f.exists():
            print(f"| {name} | failed | | | | | | |")
            continue
        r = json.loads(f.read_text())
        ref = ref or r
        du = np.max(np.abs(np.array(r["uf"]) - ref["uf"]) / np.maximum(np.abs(ref["uf"]), 1e-12))
        de = abs(r["energy"][-1] - ref["energy"][-1]) / abs(ref["energy"][-1])
        print(f"| {name} | {r['wall']:.1f} | {r['cpu']:.1f} | {r['iterations']} | {r['tangents']} | {du:.1e} | {de:.1e} | "
              f"{r['balance']:.1e} |")


if __name__ == "__main__":
    main()
