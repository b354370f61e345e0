"""Equilibration variants side by side, run time against answer, through the CLI.

    python benchmarks/bench_equilibrate_variants.py OUT ASSEMBLED_RUN_DIR
        --variants 'base=base.yaml' 'new=new.yaml' [--code base=/path/to/other/checkout] [--jobs 2]

Each variant ``name=FILE`` runs ``netforce equilibrate OUT/<name>/<network> -q -c FILE`` on the
network's ``assembled.h5`` (linked), in its own process with one numba / MKL thread, ``--jobs``
at a time; ``--code name=PATH`` runs that variant with the checkout at PATH (a baseline commit in
a git worktree), the others with this one.  A variant whose ``equilibrated.h5`` exists is not run
again.  Printed per variant, the first the reference: the process's CPU seconds, Newton
iterations (attempted), time steps and halvings as the file records them, the elastic energy and
its relative difference to the reference, and the largest distance of a node position from the
reference's (um; the same discretization), with the machine and this checkout's commit.
"""
import argparse
from pathlib import Path

import numpy as np

from _side_by_side import add_variant_args, commit, machine, run_cli, run_variants


def run(out, network, name, config, code):
    d = out / name / network.name
    d.mkdir(parents=True, exist_ok=True)
    link = d / "assembled.h5"
    if not link.exists():
        link.symlink_to((network / "assembled.h5").resolve())
    if (d / "equilibrated.h5").exists():
        return None
    status, cpu = run_cli(["equilibrate", d.resolve(), "-q", "-c", Path(config).resolve()], code, d / "equilibrate.log")
    (d / "cpu_s.txt").write_text(f"{cpu:.2f}\n")
    return status


def read(path):
    import h5py
    with h5py.File(path, "r") as h:
        a = h.attrs
        r = h["filaments/node_position"][:]  # NaN at the middle nodes
        return {"its": int(a.get("iterations_attempted", a["iterations"])), "steps": int(a["steps"]),
                "halvings": int(a["halvings"]), "E": float(a["elastic_energy_aJ"]), "r": r}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("network", type=Path)
    add_variant_args(ap)
    a = ap.parse_args(argv)
    code = run_variants(a, lambda name, config, tree: run(a.out, a.network, name, config, tree))
    print(f"\n{a.network}; {machine()}; commit {commit()}; one thread per variant, {a.jobs} at a time\n")
    print("| variant | code | CPU s | Newton its (attempted) | steps | halvings | energy, aJ | rel. diff | max node distance, um |")
    print("|---|---|---|---|---|---|---|---|---|")
    ref = None
    for name, _ in a.variants:
        d = a.out / name / a.network.name
        f = d / "equilibrated.h5"
        if not f.exists():
            print(f"| {name} | failed: {d / 'equilibrate.log'} | | | | | | | |")
            continue
        r = read(f)
        ref = ref or r
        cpu = (d / "cpu_s.txt").read_text().strip() if (d / "cpu_s.txt").exists() else "?"
        dist = (np.nanmax(np.linalg.norm(r["r"] - ref["r"], axis=-1))
                if r["r"] is not None and ref["r"] is not None and r["r"].shape == ref["r"].shape else float("nan"))
        print(f"| {name} | {code.get(name, 'this')} | {cpu} | {r['its']} | {r['steps']} | {r['halvings']} | {r['E']:.6f} | "
              f"{abs(r['E'] - ref['E']) / abs(ref['E']):.1e} | {dist:.1e} |")


if __name__ == "__main__":
    main()
