"""The numerical stress envelope: each stage run through the CLI with one parameter pushed at a time.

    python benchmarks/bench_stress_envelope.py [--out DIR] [--cap 240] [--budget 1500] [--only force,linker]
                                               [--dry-run]

From the base scene ``benchmarks/scenes/envelope_base.yaml`` (configs/tiny.yaml pulled along +n1
through 1..100 pN) one parameter is varied at a time:

* ``force``: the last pull level 100, 300, 1000 pN (the base network's equilibrium, pulled again),
  and beyond: 3000 pN;
* ``linker``: the linker beams' Young's modulus ``linkers.material.E`` x0.01, x0.1, x1, x10, x100,
  and beyond: x1000;
* ``filament``: the filaments' bending stiffness EI (``section.I``) x0.1, x1, x10, and beyond: x0.01,
  x100;
* ``dt``: the assembly time step ``assemble.dt`` x0.1, x1, x10 (the assembly time kept), and
  beyond: x40 (0.4 s, two steps);
* ``box``: the periodic box edge 3 (base), 4, 8 um at the base's filament and linker densities, and
  12, 20 um at the 4 um box's counts (dilute).  A 12 um box at the base density holds 1470
  filaments, 1.8x the paper scene, a 20 um box 8.2x: those are not run (paper-scale jobs).

Every stage (``assemble``, ``equilibrate``, ``pull``) runs as ``python -m cli.main STAGE`` in a
subprocess, one at a time, single-threaded (NUMBA_NUM_THREADS = MKL_NUM_THREADS = 1), killed after
``--cap`` seconds of wall time (``cap``: did not finish in the cap, not a failure).  The sweep
stops starting runs once ``--budget`` CPU seconds are spent (``budget``: not run).  One row per
(parameter, value, stage): status (``ok``, ``FAIL``, ``cap``, ``budget``, ``skip``: the stage before
did not finish), exit code, wall and CPU s, what the file records (assembly: Newton iterations,
sub-steps, smallest dt; equilibration: Newton iterations, pseudo-time steps, final residual; pull:
Newton iterations, refinement rounds, the worst force balance |sum R_pinned + F v| / F, and at the
last level the gap of the stored energy to the trapezoid work of the applied force, relative to the
work, beside the trapezoid bound (F_i - F_{i-1}) |dx_i| / 2 summed, relative), and the first
``error:`` line of a failed run (a traceback is reported as ``TRACEBACK: <last line>``).
Header: the commit and the ``lscpu`` model name.
"""
import argparse
import copy
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "benchmarks" / "scenes" / "envelope_base.yaml"
LEVELS = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]
STAGES = ("assemble", "equilibrate", "pull")


def _set(cfg, key, value):
    """``cfg`` with the dotted ``key`` set to ``value`` (sections created as needed)."""
    cfg = copy.deepcopy(cfg)
    d = cfg
    *path, last = key.split(".")
    for k in path:
        if d.get(k) is None:
            d[k] = {}
        d = d[k]
    d[last] = value
    return cfg


def _scaled_box(cfg, edge, density_of=None):
    """``cfg`` in a cube of ``edge`` um, the filament and linker counts of ``density_of`` (edge, counts)
    or the base's densities scaled with the volume."""
    out = copy.deepcopy(cfg)
    if density_of is None:
        v = (edge / cfg["box"][0]) ** 3
        nf, nl = round(cfg["filaments"]["count"] * v), round(cfg["linkers"]["count"] * v)
    else:
        nf, nl = density_of
    out["box"] = [float(edge)] * 3
    out["filaments"]["count"], out["linkers"]["count"] = int(nf), int(nl)
    return out


def variants(base):
    """(parameter, value label, scene config, pull levels or None, stages run)."""
    out = [("base", "x1", base, None, STAGES)]
    for top in (300.0, 1000.0, 3000.0):
        levels = LEVELS + [x for x in (200.0, 300.0, 500.0, 700.0, 1000.0, 2000.0, 3000.0) if x <= top]
        out.append(("force", f"{top:g} pN", base, levels, ("pull",)))
    for f in (0.01, 0.1, 10.0, 100.0, 1000.0):
        out.append(("linker", f"E x{f:g}", _set(base, "linkers.material.E", 1.3e9 * f), None, STAGES))
    for f in (0.01, 0.1, 10.0, 100.0):
        out.append(("filament", f"EI x{f:g}", _set(base, "section.I", 2.85e-11 * f), None, STAGES))
    for f in (0.1, 10.0, 40.0):
        out.append(("dt", f"dt x{f:g}", _set(base, "assemble.dt", 0.01 * f), None, STAGES))
    four = _scaled_box(base, 4.0)
    out.append(("box", "4 um", four, None, STAGES))
    out.append(("box", "8 um", _scaled_box(base, 8.0), None, STAGES))
    counts = (four["filaments"]["count"], four["linkers"]["count"])
    for edge in (12.0, 20.0):
        out.append(("box", f"{edge:g} um dilute", _scaled_box(base, edge, counts), None, STAGES))
    return out


def _first_error(stderr):
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    if any(ln.startswith("Traceback") for ln in lines):
        return "TRACEBACK: " + lines[-1]
    errs = [ln for ln in lines if ln.startswith("error:")]
    return errs[0] if errs else (lines[-1] if lines else "")


def run_cli(args, cap):
    """(exit code or None on the cap, wall s, CPU s of the child, stderr)."""
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", *args], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate(timeout=cap)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        code = None
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return code, wall, cpu, err


def _attrs(path):
    import h5py
    with h5py.File(path, "r") as f:
        return dict(f.attrs)


def assemble_record(run):
    a = _attrs(run / "assembled.h5")
    return f"newton {int(a['newton_iterations'])}, substeps {int(a['substeps'])}, min dt {float(a['min_dt_s']):.3g} s"


def equilibrate_record(run):
    a = _attrs(run / "equilibrated.h5")
    return (f"newton {int(a['iterations'])}, steps {int(a['steps'])}, residual {float(a['residual_norm']):.2e}"
            f" (tol {float(a['tolerance']):.0e})")


def pull_numbers(path):
    """(Newton iterations, refinement rounds, worst |sum R + F v| / F, energy gap / W, bound / W)."""
    import h5py
    with h5py.File(path, "r") as f:
        lv = f["levels"]
        F, rs, u = lv["force_pN"][:], lv["reaction_sum"][:], lv["load_point_displacement"][:]
        E, iters = lv["elastic_energy"][:], lv["iterations"][:]
        v, rounds = f.attrs["force_direction"], int(f.attrs["refinement_rounds"])
    balance = float(np.max(np.linalg.norm(rs + F[:, None] * v, axis=1) / F))
    dx = np.diff(np.concatenate([[0.0], u @ v]))
    F0 = np.concatenate([[0.0], F[:-1]])
    work = float(np.sum(0.5 * (F + F0) * dx))
    bound = float(np.sum(0.5 * (F - F0) * np.abs(dx)))
    return int(iters.sum()), rounds, balance, (float(E[-1]) - work) / work, bound / work


def pull_record(run):
    files = sorted(run.glob("pull_*.h5"))
    files = [p for p in files if not p.name.endswith(".partial.h5")]
    it, rounds, bal, gap, bound = pull_numbers(files[0])
    return (f"newton {it}, rounds {rounds}, balance {bal:.1e}, E-W {gap:+.2e} W (bound {bound:.2e} W)")


def _capped(run, stage, cap):
    """The message of a run killed at the cap: a pull's levels kept in its partial checkpoint."""
    import h5py
    msg = f"killed at the {cap:g} s cap"
    for p in run.glob("pull_*.partial.h5") if stage == "pull" else ():
        with h5py.File(p, "r") as f:
            msg += f"; {p.name} holds {int(f.attrs['levels_done'])} level(s) up to {f['levels/force_pN'][-1]:g} pN"
    return msg


RECORDS = {"assemble": assemble_record, "equilibrate": equilibrate_record, "pull": pull_record}


def stage_args(stage, scene_path, run, override):
    if stage == "assemble":
        return ["assemble", str(scene_path), "-o", str(run), "-q"]
    if stage == "equilibrate":
        return ["equilibrate", str(run), "-q"]
    return ["pull", str(run), "-q"] + (["-c", str(override)] if override else [])


def header():
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                           text=True).stdout.strip()
    model = next((ln.split(":", 1)[1].strip() for ln in subprocess.run(["lscpu"], capture_output=True, text=True)
                  .stdout.splitlines() if ln.startswith("Model name")), "?")
    return f"commit {commit}{' (modified)' if dirty else ''}; lscpu model name: {model}; one process, 1 thread"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="/tmp/netforce_envelope", help="work directory (emptied)")
    ap.add_argument("--cap", type=float, default=240.0, help="wall-time cap of one run, s")
    ap.add_argument("--budget", type=float, default=1500.0, help="CPU seconds after which no run starts")
    ap.add_argument("--only", default=None, help="comma-separated parameters (base always runs)")
    ap.add_argument("--dry-run", action="store_true", help="base and the first force row only")
    a = ap.parse_args(argv)
    out = Path(a.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    base = yaml.safe_load(BASE.read_text())
    todo = variants(base)
    if a.only:
        keep = set(a.only.split(",")) | {"base"}
        todo = [v for v in todo if v[0] in keep]
    if a.dry_run:
        todo = todo[:2]
    print(header(), flush=True)
    print(f"cap {a.cap:g} s wall per run; budget {a.budget:g} CPU s", flush=True)
    print("| parameter | value | stage | status | exit | wall s | CPU s | recorded | message |", flush=True)
    print("|---|---|---|---|---|---:|---:|---|---|", flush=True)
    spent = 0.0
    for k, (param, label, cfg, levels, stages) in enumerate(todo):
        run = out / f"{k:02d}_{param}"
        scene = out / f"{k:02d}_{param}.yaml"
        scene.write_text(yaml.safe_dump(cfg, sort_keys=False))
        override = None
        if levels is not None:  # the base's equilibrated network, pulled to other levels
            run.mkdir()
            for name in ("assembled.h5", "equilibrated.h5"):
                shutil.copy(out / "00_base" / name, run / name)
            override = out / f"{k:02d}_{param}_pull.yaml"
            override.write_text(yaml.safe_dump({"pull": {"levels": levels}}))
        failed = False
        for stage in stages:
            if failed or spent > a.budget:
                status, code, wall, cpu, rec, msg = ("skip" if failed else "budget"), "", "", "", "", ""
            else:
                code, wall, cpu, err = run_cli(stage_args(stage, scene, run, override), a.cap)
                spent += cpu
                status = "cap" if code is None else ("ok" if code == 0 else "FAIL")
                rec = RECORDS[stage](run) if code == 0 else ""
                msg = "" if code == 0 else (_capped(run, stage, a.cap) if code is None else _first_error(err))
                failed = code != 0
                wall, cpu = f"{wall:.1f}", f"{cpu:.1f}"
            print(f"| {param} | {label} | {stage} | {status} | {'' if code is None else code} | {wall} | {cpu} | "
                  f"{rec} | {msg.replace('|', '/')} |", flush=True)
    print(f"total CPU {spent:.0f} s", flush=True)


if __name__ == "__main__":
    main()
