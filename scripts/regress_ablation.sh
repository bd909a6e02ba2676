#!/usr/bin/env bash
# The feature-line regressor's ablations at small scale (the DARTs paper's Table 1 and its
# circularity study), every run on the same seeded dataset with the same budget:
#   N_y = 1, 2, 3 crease regression blocks (N_x = 3), with and without the GCN-guided STM;
#   N_y = 3 with the GCN-guided STM and the circularity loss off throughout.
# Each run trains STEPS steps (default 400, about 1.3 epochs; circularity on in the first
# epoch) and is evaluated on the held-out split. Prints a Markdown table; keeps every run's
# weights, evaluation and picture in OUT (default out/regress_ablation).
# Usage: scripts/regress_ablation.sh [DATASET_DIR]   (made with the seed 2021 when not given)
# DARTS=BINARY runs that binary instead of building target/release/darts.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -n "${DARTS:-}" ] || cargo build --release --quiet
darts="${DARTS:-target/release/darts}"
steps="${STEPS:-400}"
out="${OUT:-out/regress_ablation}"
mkdir -p "$out"
data="${1:-$out/data}"
if [ ! -f "$data/manifest.json" ]; then
  "$darts" regress data -o "$data" --size 64 --count 3000 --seed 2021 > /dev/null
fi

run() {
  local name="$1"
  shift
  rm -f "$out/$name.safetensors" "$out/$name.safetensors.adam"
  "$darts" regress train --data "$data" --weights "$out/$name.safetensors" --max-steps "$steps" \
    --circularity-epochs 1 --checkpoint-every 0 "$@" > "$out/$name.train"
  "$darts" regress eval --data "$data" --weights "$out/$name.safetensors" -o "$out/$name.json" \
    --png "$out/$name.png" --show 8 > "$out/$name.eval"
  # The "all" row: lines, template, stm, prediction, circularity; and the loops count.
  local all loops
  all="$(awk '$1 == "all" { print $3, $4, $5, $6 }' "$out/$name.eval")"
  loops="$(awk '/not winding once/ { print $(NF-2) }' "$out/$name.eval")"
  read -r template stm prediction circularity <<< "$all"
  printf '| %s | %s | %s | %s | %s | %s | %s |\n' "$name" "$*" "$template" "$stm" \
    "$prediction" "$circularity" "$loops"
}

echo "| run | options | template | STM only | prediction | circularity | not one loop |"
echo "|---|---|---|---|---|---|---|"
for ny in 1 2 3; do
  run "gcn-stm-ny$ny" --crbs "$ny"
  run "no-gcn-stm-ny$ny" --crbs "$ny" --no-gcn-stm
done
run "no-circularity-ny3" --crbs 3 --w-circ 0
