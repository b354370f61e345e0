"""Where a network's pulls spend their time: per pull, from its file (``pull_<dir>.h5``).

    python benchmarks/paper_pull_times.py RUN_DIR

Prints per pull: CPU seconds in all (``cpu_time_total_s``: every attempt, refinement and
re-equilibration), wall seconds of the final attempt's levels (``wall_time_s``) and of all
(``wall_time_total_s``), the refinement rounds and filaments, the Newton iterations of the final
attempt and the seconds per iteration, its slowest level, and the elements solved.
"""
import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    a = ap.parse_args(argv)
    from pipelines import checkpoint
    print("| pull | CPU s, all | wall s, final attempt / all | rounds (filaments) | Newton its | s / it | slowest level | elements |")
    print("|---|---|---|---|---|---|---|---|")
    for p in sorted(a.run_dir.glob("pull_*.h5")):
        if p.name.endswith(".partial.h5") or not checkpoint.is_complete(p, "pull"):
            continue
        attrs, g = checkpoint.read(p, "pull")
        lv = g["levels"]
        w = np.asarray(lv["wall_time_s"], float)
        dw = np.diff(np.concatenate([[0.0], w]))
        its = int(np.sum(lv["iterations_attempted"]))
        k = int(np.argmax(dw))
        F = np.asarray(lv["force_pN"], float)
        print(f"| {attrs['experiment']} | {attrs.get('cpu_time_total_s', np.nan):.0f} | {attrs['wall_time_s']:.0f} / "
              f"{attrs['wall_time_total_s']:.0f} | {int(attrs['refinement_rounds'])} ({[int(x) for x in attrs['refined_filaments']]}) | "
              f"{its} | {attrs['wall_time_s'] / max(its, 1):.2f} | {F[k]:g} pN, {dw[k]:.0f} s | "
              f"{len(g['filaments']['element_length'])} |")


if __name__ == "__main__":
    main()
