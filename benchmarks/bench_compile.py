"""Cold numba compile time against warm run time of the element and linker evaluation kernels.

    python benchmarks/bench_compile.py [TREE ...] [--links 3000] [--repeats 7] [--rounds 1]

Each TREE is a checkout of netforce (default: this one; e.g. ``git worktree add /tmp/old
<commit>`` to compare with an older commit).  For every tree, a fresh subprocess with an empty
``NUMBA_CACHE_DIR`` and ``NUMBA_NUM_THREADS=1`` builds the paper-scale stand-in network of
``bench_tangent.py`` (834 filaments of 4 elements in a 10 um box, ``--links`` crosslinks, all
elements and linkers loaded) and a 12-filament, 40-linker one (below the parallel thresholds),
then times the first call of each production path (cold compile, the call included) and the
median of ``--repeats`` warm calls at paper scale:

* ``hsr``/``links`` ordinary: residuals and tangents (``evaluate(tangent=True)``);
* ``hsr``/``links`` mixed: tangents at given stresses (``evaluate(tangent=True, stresses=...)``);
* each once on the small network (serial kernels) and once on the paper-scale one (parallel).

The cold column is what a clean clone (the CI) pays once per kernel signature; the warm column
is what every Newton iteration pays.  Trees are run in turn, ``--rounds`` times (medians over
rounds), so that machine load affects them alike.  Also checks that every tree gives the same
residuals and tangents (max |difference| against the first tree).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, {tree!r} + "/benchmarks")
from bench_tangent import paper_network
from beamfem.elements.linker import Crosslinks

def timed(f):
    t0 = time.perf_counter(); out = f(); return time.perf_counter() - t0, out

def paths(m, cl):
    el = m.elements
    args = (m.node_r, m.node_t, m.node_q)
    sh = el.stresses(el.strains(*args))
    sl = cl.stresses(cl.strains())
    return {{
        "hsr ordinary": lambda: el.evaluate(*args, tangent=True),
        "hsr mixed": lambda: el.evaluate(*args, tangent=True, stresses=sh),
        "links ordinary": lambda: cl.evaluate(tangent=True),
        "links mixed": lambda: cl.evaluate(tangent=True, stresses=sl),
    }}

out = {{"cold": {{}}, "warm": {{}}, "check": {{}}}}
small = paper_network_small = None
t_build, (m_big, cl_big) = timed(lambda: paper_network({links}, 0))
import bench_tangent as bt
def small_net():
    rng = np.random.default_rng(1)
    from beamfem.model import BeamModel
    polys = []
    for _ in range(12):
        c = rng.uniform(0, 2.0, 3); d = rng.normal(size=3); d /= np.linalg.norm(d)
        polys.append(np.array([c - d, c + d]))
    m = BeamModel.from_polylines(polys, 4, bt.ACTIN)
    cl = Crosslinks(m, bt.default_stiffness())
    k = 0
    while cl.n < 40:
        a, b = rng.integers(m.elements.n, size=2)
        if a // 4 != b // 4:
            cl.add((int(a), float(rng.uniform(-0.9, 0.9))), (int(b), float(rng.uniform(-0.9, 0.9))))
    m.node_r[m.node_boundary] += 0.01 * rng.normal(size=(int(m.node_boundary.sum()), 3))
    return m, cl
m_small, cl_small = small_net()
for size, (m, cl) in (("serial", (m_small, cl_small)), ("parallel", (m_big, cl_big))):
    for name, f in paths(m, cl).items():
        out["cold"][name + " " + size] = timed(f)[0]
for name, f in paths(m_big, cl_big).items():
    f()
    ts = []
    for _ in range({repeats}):
        ts.append(timed(f)[0])
    out["warm"][name] = float(np.median(ts))
    r = f()
    res, kt = (r[0], r[1]) if name.startswith("hsr") else (r[0][0], r[1][0])
    np.save({scratch!r} + "/" + name.replace(" ", "_") + "_res.npy", res)
    np.save({scratch!r} + "/" + name.replace(" ", "_") + "_kt.npy", kt)
print("RESULT " + json.dumps(out))
"""


def run_tree(tree, links, repeats, scratch):
    with tempfile.TemporaryDirectory(prefix="nbcache_") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, NUMBA_NUM_THREADS="1", MKL_NUM_THREADS="1",
                   OMP_NUM_THREADS="1", PYTHONPATH=str(tree))
        code = CHILD.format(tree=str(tree), links=links, repeats=repeats, scratch=str(scratch))
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=str(tree))
    if p.returncode != 0:
        raise SystemExit(f"{tree}: child failed\n{p.stderr[-3000:]}")
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="*", type=Path, default=[ROOT])
    ap.add_argument("--links", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rounds", type=int, default=1)
    args = ap.parse_args(argv)
    trees = [t.resolve() for t in args.trees]
    results = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        scratch = {t: Path(tmp) / f"t{i}" for i, t in enumerate(trees)}
        for r in range(args.rounds):
            for t in trees:
                scratch[t].mkdir(exist_ok=True)
                results[t].append(run_tree(t, args.links, args.repeats, scratch[t]))
                print(f"round {r + 1}/{args.rounds} {t}: done", file=sys.stderr, flush=True)
        diffs = {}
        for t in trees[1:]:
            d = 0.0
            for f in sorted(scratch[trees[0]].glob("*.npy")):
                a, b = np.load(f), np.load(scratch[t] / f.name)
                d = max(d, float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-300)))
            diffs[t] = d
    med = {t: {k: {n: float(np.median([r[k][n] for r in rs])) for n in rs[0][k]} for k in ("cold", "warm")}
           for t, rs in results.items()}
    names = [t.name or str(t) for t in trees]
    print(f"\ncold compile + first call, s (fresh cache; median of {args.rounds} round(s))\n")
    print("| path | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(trees))
    for n in med[trees[0]]["cold"]:
        print(f"| {n} | " + " | ".join(f"{med[t]['cold'][n]:.1f}" for t in trees) + " |")
    print("| **sum** | " + " | ".join(f"**{sum(med[t]['cold'].values()):.1f}**" for t in trees) + " |")
    print(f"\nwarm call at paper scale, ms (median of {args.repeats}; {args.links} links, 1 thread)\n")
    print("| path | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(trees))
    for n in med[trees[0]]["warm"]:
        print(f"| {n} | " + " | ".join(f"{1e3 * med[t]['warm'][n]:.1f}" for t in trees) + " |")
    for t, d in diffs.items():
        print(f"\nmax relative difference of residuals and tangents, {t.name} against {names[0]}: {d:.1e}")


if __name__ == "__main__":
    main()
