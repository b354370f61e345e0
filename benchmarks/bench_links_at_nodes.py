"""Crosslinks at nodes: their 12-DOF kernel against the 42-DOF kernel of a crosslink inside elements.

    python benchmarks/bench_links_at_nodes.py RUN_DIR [--repeats 9]

RUN_DIR/equilibrated.h5 is a network at the paper scenes' discretization (a node at every crosslink
attachment point, so every crosslink is in the group "at nodes").  Per call, one numba thread,
interleaved, medians of CPU times over ``--repeats``:

* ``12 DOFs``: ``Crosslinks.evaluate`` (``evaluate_links_at_nodes``: the node states into the
  linker's gradient and K_l);
* ``42 DOFs``: what ``Crosslinks.evaluate`` did for them before: ``evaluate_links`` on the two
  elements' 42 DOFs, then the 12 node columns gathered from its (n, 42, 42) output.

Both give the same numbers (the largest difference is printed, relative to the largest entry).
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from beamfem import runtime  # noqa: E402

runtime.configure()

from _side_by_side import commit, machine  # noqa: E402
from beamfem.elements import _link_kernels as lk  # noqa: E402
from pipelines.equilibrate import load_network  # noqa: E402


def through_42(cl, tangent):
    """The 42-DOF path: every crosslink's (42,) vector and (42, 42) tangent, the node columns taken."""
    _, at_nodes, local = cl.groups()
    res, kt = lk.evaluate_links(*cl._args(at_nodes), tangent)
    vec = np.take_along_axis(res, local, axis=1)
    if not tangent:
        return vec, None
    return vec, kt[np.arange(at_nodes.size)[:, None, None], local[:, :, None], local[:, None, :]]


def through_12(cl, tangent):
    vecs, blocks = cl.evaluate(tangent)
    return vecs[1], (blocks[1] if tangent else None)


def cpu_ms(f):
    """CPU milliseconds of one call."""
    t = time.process_time()
    f()
    return 1e3 * (time.process_time() - t)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    ap.add_argument("--repeats", type=int, default=9)
    a = ap.parse_args()
    net, _, _ = load_network(Path(a.run_dir) / "equilibrated.h5", "equilibrate")
    cl = net.crosslinks
    general, at_nodes, _ = cl.groups()
    rows = []
    for tangent in (False, True):
        new, old = through_12(cl, tangent), through_42(cl, tangent)  # (compiles both first)
        times = {"12": [], "42": []}
        for _ in range(a.repeats):  # interleaved
            times["12"].append(cpu_ms(lambda: through_12(cl, tangent)))
            times["42"].append(cpu_ms(lambda: through_42(cl, tangent)))
        diff = max(float(np.abs(x - y).max() / np.abs(y).max()) for x, y in zip(new, old) if x is not None)
        rows.append(("residual + tangent" if tangent else "residual", np.median(times["42"]), np.median(times["12"]),
                     diff))
    print(f"\n{a.run_dir}: {at_nodes.size} crosslinks at nodes, {general.size} inside elements; {machine()}; "
          f"commit {commit()}; one thread, medians of {a.repeats} CPU times\n")
    print("| call | 42 DOFs, ms | 12 DOFs, ms | ratio | largest difference (relative) |")
    print("|---|---|---|---|---|")
    for name, t42, t12, d in rows:
        print(f"| {name} | {t42:.1f} | {t12:.1f} | {t12 / t42:.2f} | {d:.1e} |")


if __name__ == "__main__":
    main()
