"""A network's model build, side by side: the CPU time of the model work a stage does before it solves.

    python benchmarks/bench_model_build.py RUN/r000 [--code base=WORKTREE new=.] [--repeats 3]

For each checkout (``--code name=PATH``, default this one) a process with one thread times, on the
realization in RUN (``assembled.h5``, and ``equilibrated.h5`` if present):

* ``load assembled``: ``Network.load`` of the assembled network (the model at the assembly's
  discretization, its crosslinks and binding spots);
* ``refine 1``: every element halved once (``pipelines.network.refine.refined``);
* ``crosslink nodes``: a node at every crosslink (``with_crosslink_nodes``), the equilibration's
  discretization;
* ``load equilibrated``: ``Network.load`` of the equilibrated network, as every pull starts.

Medians of ``--repeats`` CPU (process) times, after one warm-up call of each (compiled kernels
cached).  The last columns check that the checkouts build the same discretization: the element
count and the summed reference length.
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _side_by_side import ONE_THREAD, commit, machine, pair  # noqa: E402

CHILD = r"""
import json, sys, time
import numpy as np
from pathlib import Path
from beamfem import runtime
runtime.configure()
from pipelines.equilibrate import load_network
from pipelines.network.refine import refined, with_crosslink_nodes
run, repeats = Path(sys.argv[1]), int(sys.argv[2])
from pipelines.equilibrate import CROSSLINK_NODE_GAP as GAP

def timed(f):
    f()
    out = []
    for _ in range(repeats):
        t = time.process_time()
        r = f()
        out.append(time.process_time() - t)
    return float(np.median(out)), r

rows = {}
t, (net, _, _) = timed(lambda: load_network(run / "assembled.h5", "assemble"))
rows["load assembled"] = (t, net.model.elements.n, float(net.model.elements.l.sum()))
t, (net1, _) = timed(lambda: refined(net, range(len(net.model.filaments))))
rows["refine 1"] = (t, net1.model.elements.n, float(net1.model.elements.l.sum()))
t, net2 = timed(lambda: with_crosslink_nodes(net1, GAP))
rows["crosslink nodes"] = (t, net2.model.elements.n, float(net2.model.elements.l.sum()))
if (run / "equilibrated.h5").exists():
    t, (net3, _, _) = timed(lambda: load_network(run / "equilibrated.h5", "equilibrate"))
    rows["load equilibrated"] = (t, net3.model.elements.n, float(net3.model.elements.l.sum()))
print(json.dumps(rows))
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--code", type=pair, nargs="*", default=[("this", str(Path(__file__).resolve().parents[1]))])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    results = {}
    for name, code in args.code:
        code = str(Path(code).resolve())
        out = subprocess.run([sys.executable, "-c", CHILD, str(args.run.resolve()), str(args.repeats)], cwd=code,
                             env={**os.environ, **ONE_THREAD, "PYTHONPATH": code}, capture_output=True, text=True)
        if out.returncode:
            sys.exit(f"{name}: the build failed:\n{out.stderr}")
        results[name] = (json.loads(out.stdout.strip().splitlines()[-1]), commit(code))
    print(f"machine: {machine()}; one thread; medians of {args.repeats} CPU s\n")
    names = [n for n, _ in args.code]
    print("| step | " + " | ".join(f"{n} ({results[n][1]}) CPU s" for n in names) + " | elements | length sum, um |")
    print("|---|" + "---|" * len(names) + "---|---|")
    first = results[names[0]][0]
    for step in first:
        cells = [f"{results[n][0][step][0]:.3f}" for n in names]
        same = {(results[n][0][step][1], round(results[n][0][step][2], 9)) for n in names}
        geo = f"{first[step][1]} | {first[step][2]:.9f}" if len(same) == 1 else "differ: " + str(sorted(same))
        print(f"| {step} | " + " | ".join(cells) + f" | {geo} |")


if __name__ == "__main__":
    main()
