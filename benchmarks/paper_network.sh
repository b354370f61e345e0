#!/usr/bin/env bash
# One paper-scale network through every stage on one thread, as a campaign worker runs it, each
# stage timed (wall, user CPU): assembly of realization 0 of configs/paper.yaml, the
# equilibration at its configured refinement, and the six pulls one by one, under PROTOCOL
# (quasi-static: static equilibration and load continuation; paper: the damped relaxation and
# the viscous ramp, the scene's default).
#   PROTOCOL=quasi-static bash benchmarks/paper_network.sh RUN_DIR   (an existing RUN_DIR/assembled.h5 is reused)
# then: python benchmarks/paper_pull_times.py RUN_DIR
set -euo pipefail
RUN=${1:?usage: [PROTOCOL=quasi-static|paper] paper_network.sh RUN_DIR}
case "${PROTOCOL:-quasi-static}" in
  quasi-static) METHOD=static MODE=static ;;
  paper) METHOD=damped MODE=dynamic ;;
  *) echo "PROTOCOL must be quasi-static or paper, got $PROTOCOL" >&2; exit 2 ;;
esac
cd "$(dirname "$0")/.."
export NUMBA_NUM_THREADS=1 MKL_NUM_THREADS=1 OMP_NUM_THREADS=1
mkdir -p "$RUN"
[ -f "$RUN/assembled.h5" ] || /usr/bin/time -f "assemble: wall %e s, user %U s" netforce assemble configs/paper.yaml -o "$RUN" -q
/usr/bin/time -f "equilibrate: wall %e s, user %U s" netforce equilibrate "$RUN" -c configs/paper.yaml --method "$METHOD" -q
for d in +t -t +n1 -n1 +n2 -n2; do
  /usr/bin/time -f "pull $d: wall %e s, user %U s" netforce pull "$RUN" --direction="$d" -c configs/paper.yaml --mode "$MODE" -q
done
