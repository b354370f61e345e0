"""Cold numba compile time against warm run time of the element and linker evaluation kernels.

    python benchmarks/bench_compile.py [TREE ...] [--links 3000] [--repeats 7] [--rounds 1] [--warm-only]

Each TREE is a checkout of netforce (default: this one; e.g. ``git worktree add /tmp/old
<commit>`` to compare with an older commit).  For every tree, a fresh subprocess with an empty
``NUMBA_CACHE_DIR`` and ``NUMBA_NUM_THREADS=1`` builds the paper-scale stand-in network of
``bench_tangent.py`` (834 filaments of 4 elements in a 10 um box, ``--links`` crosslinks, all
elements and linkers loaded) and a 12-filament, 40-linker one (below the parallel thresholds),
then times the first call of each production path (cold compile, the call included).  Then one
process imports (and compiles) every tree in turn and times ``--repeats`` warm calls of each path
at paper scale, the trees' calls interleaved (median and minimum):

* ``hsr``/``links`` ordinary: residuals and tangents (``evaluate(tangent=True)``);
* ``hsr``/``links`` mixed: tangents at given stresses (``evaluate(tangent=True, stresses=...)``);
* ``links residual``: residuals only (``evaluate(tangent=False)``);
* each once on the small network (serial kernels) and once on the paper-scale one (the parallel
  kernels if the tree takes them on one thread; with ``threaded`` (``_hsr_kernels`` or ``beamfem._parallel``),
  the serial ones).

The cold column is what a clean clone (the CI) pays once per kernel signature; the warm column
is what every Newton iteration pays.  The cold runs of the trees alternate, ``--rounds`` times
(medians over rounds), so that machine load affects them alike.  Also checks that every tree
gives the same residuals and tangents (max |difference| against the first tree).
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

PATHS = r"""
def timed(f):
    t0 = time.perf_counter(); out = f(); return time.perf_counter() - t0, out

def paths(m, cl):
    el = m.elements
    args = (m.node_r, m.node_t, m.node_q)
    sh = el.stresses(el.strains(*args))
    sl = cl.stresses(cl.strains())
    return {
        "hsr ordinary": lambda: el.evaluate(*args, tangent=True),
        "hsr mixed": lambda: el.evaluate(*args, tangent=True, stresses=sh),
        "links ordinary": lambda: cl.evaluate(tangent=True),
        "links mixed": lambda: cl.evaluate(tangent=True, stresses=sl),
        "links residual": lambda: cl.evaluate(tangent=False),
    }

"""

CHILD = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, {tree!r} + "/benchmarks")
from bench_tangent import paper_network
from beamfem.elements.linker import Crosslinks
{paths}

out = {{"cold": {{}}}}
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
    r = f()
    res, kt = (r[0], r[1]) if name.startswith("hsr") else (r[0][0], r[1] and r[1][0])
    np.save({scratch!r} + "/" + name.replace(" ", "_") + "_res.npy", res)
    if kt is not None:
        np.save({scratch!r} + "/" + name.replace(" ", "_") + "_kt.npy", kt)
print("RESULT " + json.dumps(out))
"""

# every tree's kernels in one process (each tree's modules imported in turn and compiled there, on
# an empty cache: two trees' cache entries of one function may share a numba environment name),
# their warm calls interleaved: the trees share the machine's state
WARM = r"""
import importlib, json, sys, time
import numpy as np
{paths}
per_tree = []
for tree in {trees!r}:
    for mod in [k for k in sys.modules if k.split(".")[0] in ("beamfem", "pipelines", "bench_tangent", "oracles")]:
        del sys.modules[mod]
    sys.path[:0] = [tree, tree + "/benchmarks"]
    m, cl = importlib.import_module("bench_tangent").paper_network({links}, 0)
    p = paths(m, cl)
    for f in p.values():
        f()
    per_tree.append(p)
    del sys.path[:2]
ts = {{}}
for _ in range({repeats}):
    for name in per_tree[0]:
        for i, p in enumerate(per_tree):
            ts.setdefault(name, [[] for _ in per_tree])[i].append(timed(p[name])[0])
print("RESULT " + json.dumps(ts))
"""


def child_env(tree, cache):
    return dict(os.environ, NUMBA_CACHE_DIR=str(cache), NUMBA_NUM_THREADS="1", MKL_NUM_THREADS="1",
                OMP_NUM_THREADS="1", PYTHONPATH=str(tree))


def run_child(code, env, cwd):
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=str(cwd))
    if p.returncode != 0:
        raise SystemExit(f"{cwd}: child failed\n{p.stderr[-3000:]}")
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def run_cold(tree, links, cache, scratch):
    """Cold first calls of ``tree`` in a fresh process on the empty cache folder ``cache``."""
    code = CHILD.format(tree=str(tree), links=links, scratch=str(scratch), paths=PATHS)
    return run_child(code, child_env(tree, cache), tree)["cold"]


def run_warm(trees, links, repeats, cache):
    """Warm calls of every tree's kernels interleaved in one process (compiled there on the empty
    cache folder ``cache``): {path: [times of tree 0, times of tree 1, ...]}."""
    code = WARM.format(trees=[str(t) for t in trees], links=links, repeats=repeats, paths=PATHS)
    return run_child(code, child_env(trees[0], cache), trees[0])


def max_difference(a_dir, b_dir):
    d = 0.0
    for f in sorted(a_dir.glob("*.npy")):
        a, b = np.load(f), np.load(b_dir / f.name)
        d = max(d, float(np.abs(a - b).max() / max(np.abs(a).max(), 1e-300)))
    return d


def table(title, rows, names, fmt):
    print(f"\n{title}\n")
    print("| path | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    for n, vals in rows.items():
        print(f"| {n} | " + " | ".join(fmt(v) for v in vals) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="*", type=Path, default=[ROOT])
    ap.add_argument("--links", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--warm-only", action="store_true", help="only the interleaved warm calls")
    args = ap.parse_args(argv)
    trees = [t.resolve() for t in args.trees]
    if args.warm_only:
        args.rounds = 0
    cold = {t: [] for t in trees}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scratch = {t: tmp / f"t{i}" for i, t in enumerate(trees)}
        for r in range(args.rounds):
            for i, t in enumerate(trees):
                scratch[t].mkdir(exist_ok=True)
                cache = tmp / f"cache-{r}-{i}"
                cold[t].append(run_cold(t, args.links, cache, scratch[t]))
                print(f"round {r + 1}/{args.rounds} {t}: cold done", file=sys.stderr, flush=True)
        warm = run_warm(trees, args.links, args.repeats, tmp / "warm-cache")
        diffs = {t: max_difference(scratch[trees[0]], scratch[t]) for t in trees[1:]} if args.rounds else {}
    names = [t.name or str(t) for t in trees]
    if args.rounds:
        rows = {n: [float(np.median([c[n] for c in cold[t]])) for t in trees] for n in cold[trees[0]][0]}
        rows["**sum**"] = [sum(v[i] for v in rows.values()) for i in range(len(trees))]
        table(f"cold compile + first call, s (fresh cache; median of {args.rounds} round(s))", rows, names,
              lambda v: f"{v:.1f}")
    table(f"warm call at paper scale, ms: median (min) of {args.repeats}, trees interleaved in one process "
          f"({args.links} links, 1 thread)", {n: v for n, v in warm.items()}, names,
          lambda v: f"{1e3 * float(np.median(v)):.1f} ({1e3 * min(v):.1f})")
    for t, d in diffs.items():
        print(f"\nmax relative difference of residuals and tangents, {t.name} against {names[0]}: {d:.1e}")


if __name__ == "__main__":
    main()
