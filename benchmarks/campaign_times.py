"""Wall times of a campaign from its ``campaign_log.jsonl`` and its files (markdown tables).

    python benchmarks/campaign_times.py runs/paper_campaign

Per realization: the prepare task (assemble + equilibrate; its wall time as logged, and the
assembly's own ``wall_time_s``, summed over resumes) and the pulls (each pull file's
``wall_time_total_s``, refinement restarts included); then the sums, and the wall time of each
logged run.  A run that was killed logs no ``run`` line: its time is not in the sum of runs.
"""
import argparse
import json
from pathlib import Path

import h5py
import numpy as np


def attr(path, key):
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get(key)
    except OSError:
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path)
    a = ap.parse_args(argv)
    log = [json.loads(x) for x in (a.campaign / "campaign_log.jsonl").read_text().splitlines() if x.strip()]
    prep = {r["task"]: r for r in log if r.get("kind") == "prepare"}
    print("| realization | prepare wall s (logged) | assembly wall_time_s | crosslinks | pulls done | "
          "pull wall s each (total) | commits (assembly / pulls) |")
    print("|---|---|---|---|---|---|---|")
    tot_prep, tot_pull, n_pull = 0.0, 0.0, 0
    for rd in sorted(a.campaign.glob("r[0-9][0-9][0-9]")):
        k = int(rd.name[1:])
        asm = rd / "assembled.h5"
        w_asm = attr(asm, "wall_time_s")
        pulls = sorted(rd.glob("pull_*.h5"))
        walls = [float(attr(p, "wall_time_total_s") or np.nan) for p in pulls]
        commits = sorted({str(attr(p, "git_commit"))[:7] for p in pulls})
        with h5py.File(asm, "r") if asm.is_file() else _null() as f:
            nx = len(f["crosslinks"]["s"]) if f is not None else "-"
        p = prep.get(k)
        tot_prep += p["wall_s"] if p else 0.0
        tot_pull += float(np.nansum(walls))
        n_pull += len(pulls)
        print(f"| r{k:03d} | {p['wall_s']:.0f} | " if p else f"| r{k:03d} | - | ", end="")
        print(f"{float(w_asm):.0f} | " if w_asm is not None else "- | ", end="")
        print(f"{nx} | {len(pulls)} | {', '.join(f'{w:.0f}' for w in walls)} ({np.nansum(walls):.0f}) | "
              f"{str(attr(asm, 'git_commit'))[:7]} / {', '.join(commits) or '-'} |")
    runs = [r for r in log if r.get("kind") == "run"]
    print(f"\nprepare tasks logged: {len(prep)}, {tot_prep / 3600:.2f} h of task wall time; pulls: {n_pull}, "
          f"{tot_pull / 3600:.2f} h; on two cores at least {(tot_prep + tot_pull) / 7200:.2f} h")
    print(f"runs logged (finished): {len(runs)}, {sum(r.get('wall_s', 0.0) for r in runs) / 3600:.2f} h")


class _null:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


if __name__ == "__main__":
    main()
