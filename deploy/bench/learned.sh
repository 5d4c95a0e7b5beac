#!/bin/sh
# Every figure of BENCHMARKS.md's "Learned autonomy" section, from the
# policies in models/: one JSON summary per evaluation in OUT (default
# target/learned), and per-episode files where a table pairs them.
# Usage: deploy/bench/learned.sh [OUT]   (HALO=path/to/halo to choose the binary)
set -eu
H=${HALO:-./target/release/halo}
OUT=${1:-target/learned}
mkdir -p "$OUT"
ev() { name=$1; shift; $H eval "$@" --json > "$OUT/$name.json"; }
for p in balanced fuel-saver fast; do
  ev $p-k3 --policy $p --task inspection-multi --episodes 100 --seed 1000 --per-episode "$OUT/$p-k3.jsonl"
  ev $p-spin --policy $p --task inspection-multi --episodes 100 --seed 1000 --tumble spin
  ev $p-k2 --policy $p --task inspection-multi --agents 2 --episodes 100 --seed 1000 --per-episode "$OUT/$p-k2.jsonl"
  ev $p-k1 --policy $p --task inspection --episodes 100 --seed 1000 --per-episode "$OUT/$p-k1.jsonl"
  ev $p-rta-off --policy $p --task inspection-multi --episodes 100 --seed 1000 --rta off || true
  ev $p-waypoint --policy $p --task waypoint --episodes 100 --seed 1000
  ev $p-time --policy $p --task inspection-multi --episodes 20 --seed 1000 --until time --per-episode "$OUT/$p-time.jsonl"
  ev $p-f64 --policy $p --task inspection-multi --episodes 100 --seed 1000 --set guidance.nncs_precision=f64 \
    --per-episode "$OUT/$p-k3-f64.jsonl"
done
for c in baseline nmt; do
  ev $c-k3 --controller $c --task inspection-multi --episodes 100 --seed 1000 --per-episode "$OUT/$c-k3.jsonl"
  ev $c-spin --controller $c --task inspection-multi --episodes 100 --seed 1000 --tumble spin
  ev $c-k2 --controller $c --task inspection-multi --agents 2 --episodes 100 --seed 1000 --per-episode "$OUT/$c-k2.jsonl"
  ev $c-k1 --controller $c --task inspection --episodes 100 --seed 1000 --per-episode "$OUT/$c-k1.jsonl"
done
ev baseline-rta-off --controller baseline --task inspection-multi --episodes 100 --seed 1000 --rta off || true
ev baseline600-time --controller baseline --task inspection-multi --episodes 20 --seed 1000 --until time --per-episode "$OUT/baseline600-time.jsonl"
ev baseline1200-time --controller baseline --set guidance.hop_time_s=1200 --task inspection-multi --episodes 20 --seed 1000 \
  --until time --per-episode "$OUT/baseline1200-time.jsonl"
ev nmt-time --controller nmt --task inspection-multi --episodes 20 --seed 1000 --until time --per-episode "$OUT/nmt-time.jsonl"
ev balanced-6dof --policy balanced --task inspection-6dof --episodes 100 --seed 1000
ev docking --policy docking --task docking --episodes 100 --seed 1000 --per-episode "$OUT/docking.jsonl"
ev docking-rta-off --policy docking --task docking --episodes 100 --seed 1000 --rta off || true
$H up --task docking --out "$OUT/up-docking" --json > "$OUT/up-docking.json"
for f in ppo-inspection:inspection ppo-inspection-6dof:inspection-6dof; do
  p=${f%%:*}; t=${f#*:}
  ev $p --policy $p --task $t --episodes 100 --seed 1000 || true
  ev $p-rta --policy $p --task $t --episodes 100 --seed 1000 --rta inspection-1v1 || true
done
for p in balanced fuel-saver fast; do
  for c in baseline600 baseline1200 nmt; do
    $H compare "$OUT/$p-time.jsonl" "$OUT/$c-time.jsonl" --json > "$OUT/compare-$p-$c.json"
  done
  $H compare "$OUT/$p-k3.jsonl" "$OUT/$p-k3-f64.jsonl" --json > "$OUT/compare-$p-f32-f64.json"
done
echo "done: $OUT"
