"""Times of a campaign, per realization and per stage, from its ``campaign_log.jsonl`` and its files
(markdown tables).

    python benchmarks/campaign_times.py runs/paper_paper_campaign

Per realization: the wall seconds of its assemble and equilibrate tasks as logged (one thread
each; a task resumed after a kill is logged once per finished attempt, and its times are summed),
the crosslinks, and each pull's wall seconds as logged; the commits of the assembly and the
pulls.  Then per stage: tasks, sum, median and largest, and the slowest pull by name with its
CPU seconds (``cpu_time_total_s`` of its file) and Newton iterations; the CPU seconds per stage
that the files record (``cpu_time_s`` of ``assembled.h5``, ``cpu_time_total_s`` of
``equilibrated.h5`` and of the pull files); and the logged runs of the campaign (a run that was
killed logs no ``run`` line).
"""
import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pipelines.pull import output_name  # noqa: E402

STAGES = ("assemble", "equilibrate", "pull")


def attr(path, key):
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get(key)
    except OSError:
        return None


def task_times(log):
    """{stage: {(realization, experiment or None): summed wall s}} from the log's task lines; task
    names are ``<stage>-<hash>/rNNN[/experiment]``."""
    out = {s: defaultdict(float) for s in STAGES}
    for r in log:
        if r.get("kind") in out:
            parts = r["task"].split("/")
            out[r["kind"]][(parts[1], parts[2] if len(parts) > 2 else None)] += r["wall_s"]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path)
    a = ap.parse_args(argv)
    log = [json.loads(x) for x in (a.campaign / "campaign_log.jsonl").read_text().splitlines() if x.strip()]
    t = task_times(log)
    print("| realization | assemble wall s | equilibrate wall s | crosslinks | pulls, wall s each (total) | "
          "commits (assembly / pulls) |")
    print("|---|---|---|---|---|---|")
    for rd in sorted(a.campaign.glob("r[0-9][0-9][0-9]")):
        asm = rd / "assembled.h5"
        nx = "-"
        if asm.is_file():
            with h5py.File(asm, "r") as f:
                nx = len(f["crosslinks"]["s"])
        pulls = {e: w for (r, e), w in t["pull"].items() if r == rd.name}
        commits = sorted({str(attr(p, "git_commit"))[:7] for p in rd.glob("pull_*.h5")})
        ta, te = t["assemble"].get((rd.name, None)), t["equilibrate"].get((rd.name, None))
        print(f"| {rd.name} | {ta or 0:.0f} | {te or 0:.0f} | {nx} | "
              f"{', '.join(f'{e} {w:.0f}' for e, w in sorted(pulls.items()))} ({sum(pulls.values()):.0f}) | "
              f"{str(attr(asm, 'git_commit'))[:7]} / {', '.join(commits) or '-'} |")
    print("\n| stage | tasks | wall s, sum | median | largest |")
    print("|---|---|---|---|---|")
    total = 0.0
    for s in STAGES:
        w = np.array(list(t[s].values()))
        total += w.sum()
        if w.size:
            print(f"| {s} | {w.size} | {w.sum():.0f} | {np.median(w):.1f} | {w.max():.1f} |")
    print(f"| all | {sum(len(v) for v in t.values())} | {total:.0f} ({total / 3600:.2f} h; on two cores at least "
          f"{total / 7200:.2f} h) | | |")
    _cpu_table(a.campaign)
    if t["pull"]:
        (r, e), w = max(t["pull"].items(), key=lambda kv: kv[1])
        f = a.campaign / r / output_name(e)
        its = None
        if f.is_file():
            with h5py.File(f, "r") as h:
                its = int(h["levels"]["iterations_attempted"][:].sum())
        print(f"\nslowest pull: {r} {e}, {w:.0f} wall s, {attr(f, 'cpu_time_total_s') or float('nan'):.0f} CPU s, "
              f"{its} Newton iterations (attempted)")
    runs = [r for r in log if r.get("kind") == "run"]
    print(f"runs logged (finished): {len(runs)}, {sum(r.get('wall_s', 0.0) for r in runs) / 3600:.2f} h")


# the CPU seconds each stage's file records (files of older commits lack them)
CPU_ATTRS = {"assemble": ("assembled.h5", "cpu_time_s"), "equilibrate": ("equilibrated.h5", "cpu_time_total_s"),
             "pull": ("pull_*.h5", "cpu_time_total_s")}


def _cpu_table(campaign):
    """Per stage: the CPU seconds its files record (sum, median, largest), and how many files do."""
    print("\n| stage | files recording CPU s | CPU s, sum | median | largest |")
    print("|---|---|---|---|---|")
    for stage, (pattern, key) in CPU_ATTRS.items():
        files = sorted(p for rd in campaign.glob("r[0-9][0-9][0-9]") for p in rd.glob(pattern)
                       if not p.name.endswith(".partial.h5"))
        c = np.array([v for v in (attr(p, key) for p in files) if v is not None], float)
        cells = f"{c.sum():.0f} | {np.median(c):.1f} | {c.max():.1f}" if c.size else "- | - | -"
        print(f"| {stage} | {c.size} of {len(files)} | {cells} |")


if __name__ == "__main__":
    main()
