#!/usr/bin/env bash
# The paper's two campaigns end to end, from a frozen checkout, with their analyses:
#
#     benchmarks/campaigns.sh [COMMIT]      # default: HEAD
#
# 1. `netforce campaign configs/paper.yaml -o runs/paper_campaign -j 2`, then `netforce analyze`;
# 2. `netforce campaign configs/elongated.yaml -o runs/elongated_campaign -j 2`, then `netforce analyze`.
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
for scene in paper elongated; do
    out="$ROOT/runs/${scene}_campaign"
    /usr/bin/time -v python -m cli.main campaign "$FROZEN/configs/$scene.yaml" -o "$out" -j 2 \
        >> "$ROOT/runs/${scene}_campaign.log" 2>&1
    /usr/bin/time -v python -m cli.main analyze "$out" >> "$ROOT/runs/${scene}_campaign_analyze.log" 2>&1
done
