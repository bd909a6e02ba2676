#!/usr/bin/env bash
# Reproduces the shipped feature-line regressor and its bundled example (run from anywhere; builds
# the release binary first; about 30 minutes on two cores):
#   data/regress/weights.safetensors  the small network trained 8 epochs on 3000 seeded renders
#   data/regress/image.png, camera.json, lines.json, sample.json
#                                     held-out test sample 459 (a long-sleeve dress in the A-pose)
# Everything is seeded (dataset 2021, training 2024): the dataset is byte-identical on every
# machine, and two runs of the training give identical tensors (checked on this machine with 2
# threads and with 1; the header may list its metadata in another order). Another CPU may round
# differently.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
darts=target/release/darts
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

"$darts" regress data -o "$work/data" --size 64 --count 3000 --seed 2021
"$darts" regress train --data "$work/data" --weights "$work/weights.safetensors" --epochs 8 \
  --seed 2024
"$darts" regress export --data "$work/data" --sample 459 -o "$work/bundle"

mkdir -p data/regress
cp "$work/weights.safetensors" data/regress/weights.safetensors
cp "$work/bundle/image.png" "$work/bundle/camera.json" "$work/bundle/lines.json" \
  "$work/bundle/sample.json" data/regress/
echo "data/regress/: weights.safetensors image.png camera.json lines.json sample.json regenerated"
