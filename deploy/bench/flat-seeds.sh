#!/bin/sh
# Flat PPO over training seeds (BENCHMARKS.md -> Flat PPO): the README's
# ppo-inspection command with each seed, then the 100 held-out episodes.
# Two trainings run at once (one per core); about 10 min of CPU each.
# Usage: deploy/bench/flat-seeds.sh [OUT] [SEED...]   (default seeds 2-10;
# seed 1 is the shipped models/ppo-inspection)   HALO=path/to/halo,
# STEPS=N for a shorter run (default the README's 5000000)
set -eu
H=${HALO:-./target/release/halo}
OUT=${1:-target/flat-seeds}
[ $# -gt 0 ] && shift
SEEDS=${*:-2 3 4 5 6 7 8 9 10}
mkdir -p "$OUT"
one() {
  s=$1
  $H train --task inspection --algo ppo --steps "${STEPS:-5000000}" --seed "$s" --out "$OUT/seed$s" > "$OUT/seed$s.train.log" 2>&1
  $H eval --policy "$OUT/seed$s" --task inspection --episodes 100 --seed 1000 \
    --per-episode "$OUT/seed$s.jsonl" --json > "$OUT/seed$s.json" || true # 1: a crash (in the JSON)
}
i=0
for s in $SEEDS; do
  one "$s" &
  i=$((i + 1))
  [ $((i % 2)) -eq 0 ] && wait
done
wait
$H eval --policy ppo-inspection --task inspection --episodes 100 --seed 1000 \
  --per-episode "$OUT/seed1.jsonl" --json > "$OUT/seed1.json" || true
# One line per seed; then the per-seed mean coverage, and the coverage of
# every episode of every seed pooled: mean, median, IQM (25 % trimmed
# mean, as rliable's) and worst.
field() { sed -n "s/.*\"$1\":\([^,}]*\).*/\1/p" "$2"; }
stats() {
  sort -g | awk -v what="$1" '{v[NR] = $1; t += $1} END {
    m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2
    k = int(NR / 4); q = 0; for (i = k + 1; i <= NR - k; i++) q += v[i]
    printf "%s %d: coverage mean %.4f, median %.4f, IQM %.4f, worst %.4f\n", what, NR, t / NR, m, q / (NR - 2 * k), v[1]
  }'
}
for s in 1 $SEEDS; do
  echo "seed $s coverage_mean $(field coverage_mean "$OUT/seed$s.json") success_rate $(field success_rate "$OUT/seed$s.json")"
done | tee "$OUT/summary.txt"
awk '{print $4}' "$OUT/summary.txt" | stats seeds | tee -a "$OUT/summary.txt"
for s in 1 $SEEDS; do cat "$OUT/seed$s.jsonl"; done | field coverage /dev/stdin | stats episodes | tee -a "$OUT/summary.txt"
echo "done: $OUT"
