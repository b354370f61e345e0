#!/usr/bin/env bash
# The mid scene's networks (the sweep folder of benchmarks/scenes/mid_refine.yaml, uniform
# refinement 0-3) equilibrated and pulled with a node at every crosslink (equilibrate:
# {crosslink_nodes: true}) after 0-3 halvings, and today's uniform refinement 2 pulled again
# beside them (its equilibria reused), and the crosslink nodes of refinement 0 pulled with the paper
# scene's refinement near the load, one thread per run, two runs at a time:
#   bash benchmarks/mid_crosslink_nodes.sh runs/mid_refine runs/mid_xn
# then: python benchmarks/bench_discretization.py runs/mid_refine runs/mid_xn
#       python benchmarks/bench_discretization.py runs/mid_refine runs/mid_xn --reference 'crosslink_nodes,refine=3'
set -euo pipefail
UNIFORM=$(realpath "${1:?usage: mid_crosslink_nodes.sh UNIFORM_SWEEP_DIR OUT_DIR}")
OUT=$(realpath -m "${2:?usage: mid_crosslink_nodes.sh UNIFORM_SWEEP_DIR OUT_DIR}")
cd "$(dirname "$0")/.."
export NUMBA_NUM_THREADS=1 MKL_NUM_THREADS=1 OMP_NUM_THREADS=1
runs=$(cd "$UNIFORM/points/equilibrate.refine=0" && ls -d r[0-9][0-9][0-9])

point() {  # NAME REFINE: equilibrate with crosslink nodes after REFINE halvings, then the six pulls
  local dir="$OUT/points/$1"
  mkdir -p "$dir"
  printf 'equilibrate: {refine: %s, crosslink_nodes: true}\n' "$2" > "$dir/override.yaml"
  for r in $runs; do
    mkdir -p "$dir/$r"
    ln -sf "$(realpath "$UNIFORM/points/equilibrate.refine=0/$r/assembled.h5")" "$dir/$r/assembled.h5"
    netforce equilibrate "$dir/$r" -c "$dir/override.yaml" -q
    netforce pull "$dir/$r" -q
  done
}

uniform2() {  # today's pulls of uniform refinement 2 from its stored equilibria
  local dir="$OUT/points/uniform,refine=2"
  for r in $runs; do
    mkdir -p "$dir/$r"
    ln -sf "$(realpath "$UNIFORM/points/equilibrate.refine=2/$r/equilibrated.h5")" "$dir/$r/equilibrated.h5"
    netforce pull "$dir/$r" -q
  done
}

near() {  # the crosslink-node equilibria of refinement 0, pulled with the paper scene's refine_near: [2.0]
  local dir="$OUT/points/crosslink_nodes,refine=0,refine_near=2"
  mkdir -p "$dir"
  printf 'pull: {refine_near: [2.0]}\n' > "$dir/override.yaml"
  for r in $runs; do
    mkdir -p "$dir/$r"
    ln -sf "$OUT/points/crosslink_nodes,refine=0/$r/equilibrated.h5" "$dir/$r/equilibrated.h5"
    netforce pull "$dir/$r" -c "$dir/override.yaml" -q
  done
}

(point "crosslink_nodes,refine=0" 0; point "crosslink_nodes,refine=1" 1; near; uniform2) &
(point "crosslink_nodes,refine=3" 3; point "crosslink_nodes,refine=2" 2) &
wait
