"""Assembly variants side by side, run time against network, through the CLI.

    python benchmarks/bench_assemble_variants.py OUT --variants base=configs/paper.yaml new=configs/paper.yaml
        [--code base=/path/to/other/checkout] [--realization 0] [--jobs 2]

Each variant ``name=SCENE`` runs ``netforce assemble SCENE -o OUT/<name>/r<K> --realization K -q``
in its own process with one numba / MKL thread, ``--jobs`` at a time; ``--code name=PATH`` runs that variant with the checkout at PATH (a
baseline commit in a git worktree), the others with this one.  A variant whose ``assembled.h5``
exists is not run again.  Printed per variant, the first the reference: the process's CPU
seconds and their ratio to the reference, Newton iterations and sub-steps as the file records
them, the crosslinks and the mean segment between crosslinks (``network_stats.segment_lengths``), and
whether the crosslinks are the reference's (the same filament pairs), with the machine and this
checkout's commit.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

from _side_by_side import ROOT, add_variant_args, commit, machine, run_cli, run_variants

sys.path.insert(0, str(ROOT))


def run(out, realization, name, scene, code):
    d = out / name / f"r{realization:03d}"
    if (d / "assembled.h5").exists():
        return None
    d.mkdir(parents=True, exist_ok=True)
    status, cpu = run_cli(["assemble", Path(scene).resolve(), "-o", d.resolve(), "--realization", realization, "-q"],
                          code, d / "assemble.log")
    (d / "cpu_s.txt").write_text(f"{cpu:.2f}\n")
    return status


def read(path):
    import h5py
    from pipelines.analysis.network_stats import segment_lengths
    with h5py.File(path, "r") as h:
        a = h.attrs
        net = {"crosslinks": {k: h["crosslinks"][k][:] for k in ("filament", "s")},
               "filaments": {"endpoints": h["filaments/endpoints"][:]}}
        pairs = np.sort(net["crosslinks"]["filament"], axis=1)
        return {"its": int(a["newton_iterations"]), "substeps": int(a["substeps"]),
                "n": len(pairs), "pairs": pairs, "segment": float(segment_lengths(net).mean())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--realization", type=int, default=0)
    add_variant_args(ap)
    a = ap.parse_args(argv)
    code = run_variants(a, lambda name, scene, tree: run(a.out, a.realization, name, scene, tree))
    print(f"\nrealization {a.realization}; {machine()}; commit {commit()}; one thread per variant, {a.jobs} at a time\n")
    print("| variant | scene | code | CPU s | ratio | Newton its | sub-steps | crosslinks | mean segment, um | same crosslinks |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    ref = ref_cpu = None
    for name, scene in a.variants:
        d = a.out / name / f"r{a.realization:03d}"
        f = d / "assembled.h5"
        if not f.exists():
            print(f"| {name} | {scene} | failed: {d / 'assemble.log'} | | | | | | | |")
            continue
        r = read(f)
        cpu = float((d / "cpu_s.txt").read_text()) if (d / "cpu_s.txt").exists() else float("nan")
        ref, ref_cpu = (ref, ref_cpu) if ref is not None else (r, cpu)
        same = r["pairs"].shape == ref["pairs"].shape and bool(np.array_equal(r["pairs"], ref["pairs"]))
        print(f"| {name} | {scene} | {code.get(name, 'this')} | {cpu:.1f} | {cpu / ref_cpu:.2f} | {r['its']} | {r['substeps']} | "
              f"{r['n']} | {r['segment']:.3f} | {'yes' if same else 'no'} |")


if __name__ == "__main__":
    main()
