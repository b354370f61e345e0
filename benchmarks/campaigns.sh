#!/usr/bin/env bash
# The paper's two campaigns end to end, from a frozen checkout, with their analyses:
#
#     [PROTOCOL=paper|quasi-static] benchmarks/campaigns.sh [COMMIT]      # default: paper, HEAD
#
# 1. `netforce campaign configs/paper.yaml --protocol P -o runs/paper_P_campaign -j 2`, then `netforce analyze`;
# 2. `netforce campaign configs/elongated.yaml --protocol P -o runs/elongated_P_campaign -j 2`, then
#    `netforce analyze`.
#
# The code runs from a git worktree of COMMIT in ../frozen (created if missing), so that editing the
# working tree meanwhile changes nothing in a run that takes hours; rerunning the script resumes
# both campaigns where they stopped (finished stages are skipped).  Wall times: /usr/bin/time in
# runs/<campaign>.log, and one line per task and per run in runs/<campaign>/campaign_log.jsonl.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
FROZEN="${FROZEN:-$(dirname "$ROOT")/frozen}"
COMMIT="${1:-$(git -C "$ROOT" rev-parse HEAD)}"
if [ ! -d "$FROZEN" ]; then
    git -C "$ROOT" worktree add --detach "$FROZEN" "$COMMIT"
else
    git -C "$FROZEN" checkout -q --detach "$COMMIT"
fi
export PYTHONPATH="$FROZEN" NUMBA_NUM_THREADS=1 MKL_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
cd "$FROZEN"  # the frozen packages come first on sys.path (python -m puts the cwd first)
mkdir -p "$ROOT/runs"
PROTOCOL="${PROTOCOL:-paper}"
for scene in paper elongated; do
    name="${scene}_${PROTOCOL}_campaign"
    out="$ROOT/runs/$name"
    /usr/bin/time -v python -m cli.main campaign "$FROZEN/configs/$scene.yaml" --protocol "$PROTOCOL" -o "$out" -j 2 \
        >> "$ROOT/runs/$name.log" 2>&1
    /usr/bin/time -v python -m cli.main analyze "$out" >> "$ROOT/runs/${name}_analyze.log" 2>&1
done
