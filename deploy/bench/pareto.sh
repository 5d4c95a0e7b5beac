#!/bin/sh
# The Pareto plot beside BENCHMARKS.md: every learned set and the classical
# controllers, tuned (baseline hop time swept 300-2400 s; nmt), with 1, 2
# and 3 deputies, 20 held-out seeds each; then `halo pareto` draws them.
# Usage: deploy/bench/pareto.sh [OUT]   (HALO=path/to/halo to choose the binary)
set -eu
H=${HALO:-./target/release/halo}
OUT=${1:-target/pareto}
mkdir -p "$OUT"
for k in 1 2 3; do
  for p in balanced fast fuel-saver; do
    $H eval --policy $p --task inspection-multi --agents $k --episodes 20 --seed 1000 \
      --per-episode "$OUT/$p-$k.jsonl" --json > /dev/null
  done
  for h in 300 600 900 1200 1800 2400; do
    $H eval --controller baseline --set guidance.hop_time_s=$h --task inspection-multi --agents $k \
      --episodes 20 --seed 1000 --per-episode "$OUT/baseline-$h-$k.jsonl" --json > /dev/null
  done
  $H eval --controller nmt --task inspection-multi --agents $k --episodes 20 --seed 1000 \
    --per-episode "$OUT/nmt-$k.jsonl" --json > /dev/null
done
$H pareto "$OUT"/*.jsonl --png pareto.png
$H pareto "$OUT"/*.jsonl --json > "$OUT/pareto.json"
