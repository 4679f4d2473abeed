#!/bin/bash
# A/B of the `deepgait bench` figures: revision REV (default HEAD~1) against the working tree,
# alternating before/after for ROUNDS rounds (default 3) so that load hits both alike.
#   bash scripts/bench_ab.sh 0c57738 3      -> out/bench_ab/{before,after}_{sim,controller,planner,feasibility}_R.json
set -euo pipefail
REV=${1:-HEAD~1}
ROUNDS=${2:-3}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=$ROOT/out/bench_ab
BEFORE=$(mktemp -d)
trap 'rm -rf "$BEFORE"' EXIT
git -C "$ROOT" archive "$REV" | tar -x -C "$BEFORE"
mkdir -p "$OUT"
export OMP_NUM_THREADS=1
bench() {  # tree tag name args...
  local tree=$1 tag=$2 name=$3; shift 3
  (cd "$tree" && PYTHONPATH="$tree" python -m deepgait_warp bench "$@" --json > "$OUT/${tag}_${name}_$R.json")
}
for R in $(seq 1 "$ROUNDS"); do
  for TAG in before after; do
    TREE=$BEFORE; [ "$TAG" = after ] && TREE=$ROOT
    bench "$TREE" $TAG sim sim --terrain flat_world --num-envs 256 --steps 400
    bench "$TREE" $TAG controller controller --num-envs 64 --steps 200
    bench "$TREE" $TAG planner planner --terrain temple_ascent --num-envs 256 --steps 20
    bench "$TREE" $TAG feasibility feasibility --num 2000
    echo "round $R $TAG done" >&2
  done
done
echo "wrote $OUT" >&2
