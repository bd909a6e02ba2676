#!/usr/bin/env bash
# Trains and measures SCALE on every garment with the README's commands and prints the README's
# table: scripts/scale_all.sh OUT [GARMENT...] (all nine by default; about 1 min of data and
# 10-15 min of training per garment on 2 cores). Each garment's data, model, loss curve and
# tables land in OUT; a model already there with its `.adam` file resumes (or is kept when done).
# SIMULATE=1 takes the truth from the cloth simulator (`scale data --simulate`; about 2.5 min of
# data per garment).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { echo "usage: scripts/scale_all.sh OUT [GARMENT...]" >&2; exit 2; }
out="$1"; shift
garments=("$@")
[ ${#garments[@]} -gt 0 ] || garments=(long-sleeve-dress short-sleeve-dress no-sleeve-dress
  long-sleeve-upper short-sleeve-upper no-sleeve-upper long-pants short-pants skirt)
mkdir -p "$out"
cargo build --release --quiet
darts=target/release/darts
for g in "${garments[@]}"; do
  simulate=()
  [ "${SIMULATE:-0}" = 1 ] && simulate=(--simulate)
  [ -f "$out/$g.safetensors" ] || "$darts" scale data "${simulate[@]}" --garment "$g" --points 8192 -o "$out/$g.safetensors"
  "$darts" scale train --data "$out/$g.safetensors" --steps 240 --batch 2 \
    --losses "$out/$g-losses.csv" -o "$out/$g-model.safetensors"
  "$darts" scale eval --data "$out/$g.safetensors" --weights "$out/$g-model.safetensors" \
    --json "$out/$g-grid.json" > /dev/null
  "$darts" scale eval --data "$out/$g.safetensors" --weights "$out/$g-model.safetensors" \
    --sampling adaptive:10192 --json "$out/$g-adaptive.json" > /dev/null
done
python3 scripts/scale_table.py "$out"
