"""The static pull's Newton tolerances, run time against answer: whole pulls under variants of
``numerics.pull`` keys, side by side, through the CLI.

    python benchmarks/bench_pull_tolerance.py OUT RUN_DIR [RUN_DIR ...] [--directions +t,-t,...]
        [--variants 'tight={tol_res: 1.0e-8, tol_inc: 1.0e-9}' 'loose={tol_res: 1.0e-6, tol_inc: 1.0e-6}']
        [--set '{pull: {refine_near: [2.0]}}'] [--jobs 2]

For every variant (``name={numerics.pull keys}``, YAML), network (``RUN_DIR/equilibrated.h5``) and
direction: ``netforce pull OUT/<variant>/<network> --direction=D -q -c <override>`` in its own
process with one numba / MKL thread, ``--jobs`` at a time, the variants of one pull started one
after the other so that they run side by side.  The override holds ``--set`` and the variant's
keys; ``--code name=PATH`` runs that variant with the checkout at PATH (a baseline commit in a git
worktree), the others with this one.  A pull that already has its file in OUT is not run again; a network's cached refinement
near the load (``RUN_DIR/refined_near*.h5``) is copied, so that no variant pays for it.

Printed per variant, the first variant the reference: the pulls' CPU seconds as their files record
them (the refinement near the load included in the first pull of each network), their sum and its
ratio to the reference; Newton iterations (attempted); over the pulls, the largest and the median
of the largest relative difference of the load point's displacement along the force over the
levels (u.f); the largest relative difference of the stored energy over the levels; the largest
difference of an element's energy at the last level, aJ; the largest force imbalance
|sum of reactions + F v| / F over the levels.
"""
import argparse
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import yaml

from _side_by_side import ROOT, commit, machine, pair, run_cli

DIRECTIONS = "+t,-t,+n1,-n1,+n2,-n2"


def variant(text):
    name, _, body = text.partition("=")
    return name, (yaml.safe_load(body) or {})


def prepare(out, runs, variants, common):
    """OUT/<variant>/<network>/equilibrated.h5 as links, and each variant's override file."""
    for name, keys in variants:
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        cfg = {**common, "numerics": {**common.get("numerics", {}),
                                      "pull": {**common.get("numerics", {}).get("pull", {}), **keys}}}
        (d / "override.yaml").write_text(yaml.safe_dump(cfg))
        for run in runs:
            (d / run.name).mkdir(exist_ok=True)
            link = d / run.name / "equilibrated.h5"
            if not link.exists():
                link.symlink_to((run / "equilibrated.h5").resolve())
            for cache in run.glob("refined_near*.h5"):  # the network's refinement near the load, if computed
                if not (d / run.name / cache.name).exists():
                    shutil.copy(cache, d / run.name / cache.name)


def pull(out, name, run, direction, code=ROOT):
    d = out / name
    if (d / run.name / f"pull_{direction}.h5").exists():
        return
    run_cli(["pull", (d / run.name).resolve(), f"--direction={direction}", "-q", "-c", (d / "override.yaml").resolve()],
            code, d / run.name / f"pull_{direction}.log")


def read(path):
    import h5py
    with h5py.File(path, "r") as h:
        lv = h["levels"]
        v = np.asarray(h.attrs["force_direction"])
        F = lv["force_pN"][:]
        return {"cpu": float(h.attrs["cpu_time_total_s"]), "its": int(lv["iterations_attempted"][:].sum()),
                "uf": lv["load_point_displacement"][:] @ v, "E": lv["elastic_energy"][:],
                "elem": lv["element_energy"][-1], "balance": float(np.max(np.abs(lv["reaction_sum"][:] + F[:, None] * v).max(axis=1) / F))}


def table(out, runs, variants, directions):
    rows, ref = [], {}
    for name, _ in variants:
        got = {}
        for run in runs:
            for d in directions:
                f = out / name / run.name / f"pull_{d}.h5"
                if f.exists():
                    got[(run.name, d)] = read(f)
        ref = ref or got
        both = [k for k in got if k in ref]
        duf = [np.max(np.abs(got[k]["uf"] - ref[k]["uf"]) / np.abs(ref[k]["uf"])) for k in both]
        dE = [np.max(np.abs(got[k]["E"] - ref[k]["E"]) / np.abs(ref[k]["E"])) for k in both]
        de = [np.abs(got[k]["elem"] - ref[k]["elem"]).max() for k in both]
        cpu, cref = sum(got[k]["cpu"] for k in both), sum(ref[k]["cpu"] for k in both)
        rows.append(f"| {name} | {len(got)} | {cpu:.1f} | {cpu / cref:.2f} | {sum(got[k]['its'] for k in both)} | "
                    f"{max(duf):.1e} / {np.median(duf):.1e} | {max(dE):.1e} | {max(de):.1e} | "
                    f"{max(g['balance'] for g in got.values()):.1e} |")
    print(f"\n{', '.join(str(r) for r in runs)}; directions {','.join(directions)}; {machine()}; commit {commit()}; "
          "one thread per pull\n")
    print("| variant | pulls | CPU s | ratio | Newton its (attempted) | u.f max / median | energy | element energy, aJ "
          "| force balance |")
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--directions", default=DIRECTIONS)
    ap.add_argument("--variants", type=variant, nargs="+",
                    default=[("tight", {"tol_res": 1.0e-8, "tol_inc": 1.0e-9}),
                             ("loose", {"tol_res": 1.0e-6, "tol_inc": 1.0e-6})])
    ap.add_argument("--set", type=yaml.safe_load, default={}, help="override keys common to the variants (YAML)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--code", nargs="*", default=[], help="name=PATH: run that variant with the checkout at PATH")
    a = ap.parse_args(argv)
    code = dict(pair(c) for c in a.code)
    directions = a.directions.split(",")
    prepare(a.out, a.runs, a.variants, a.set)
    tasks = [(name, run, d) for run in a.runs for d in directions for name, _ in a.variants]
    with ThreadPoolExecutor(a.jobs) as pool:
        list(pool.map(lambda t: pull(a.out.resolve(), *t, code.get(t[0], ROOT)), tasks))
    table(a.out, a.runs, a.variants, directions)


if __name__ == "__main__":
    main()
