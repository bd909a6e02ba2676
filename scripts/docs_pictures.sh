#!/usr/bin/env bash
# Regenerates the README's pictures in docs/ from the commands that make them (run from anywhere;
# builds the release binary first). Nothing in docs/ is drawn by hand.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
darts=target/release/darts
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

"$darts" templates render -o "$work/templates.png"
"$darts" demo -o "$work/demo" > /dev/null
"$darts" eval-fit -o "$work/eval" > /dev/null
"$darts" animate --library data/templates --category long-sleeve-upper \
  --motion data/motion/01_01.bvh --frames 0..20 --correct -o "$work/animate" > /dev/null
"$darts" animate --category skirt --motion data/motion/01_01.bvh --fps 24 --frames 1..241 \
  --simulate -o "$work/simulate" > /dev/null
"$darts" scale infer --weights data/scale/skirt.safetensors --pose 600 \
  -o "$work/scale_points.ply" --png "$work/scale_points.png" > /dev/null
"$darts" scale infer --weights data/scale/skirt.safetensors -o "$work/scale_rest.ply" > /dev/null
"$darts" fit --category skirt --lines "$work/demo/flared-skirt/targets.json" \
  --prior data/makehuman/body_apose.obj --scan "$work/scale_rest.ply" -o "$work/scale_fit" > /dev/null
"$darts" reconstruct data/regress/image.png --camera data/regress/camera.json \
  -o "$work/reconstruct" > /dev/null
"$darts" regress data -o "$work/regress" --count 54 --size 64 --warps 3 --held-out 2 --seed 99 \
  --sheet 1 > /dev/null
"$darts" regress eval --data "$work/regress" --png "$work/regress_lines.png" > /dev/null

cp "$work/templates.png" docs/templates.png
cp "$work/demo/fits.png" docs/demo_fits.png
cp "$work/demo/arap/body.png" docs/demo_body.png
cp "$work/eval/eval.png" docs/eval_fit.png
cp "$work/animate/frames.png" docs/animate_frames.png
cp "$work/simulate/frames.png" docs/sim_skirt.png
cp "$work/scale_points.png" docs/scale_points.png
cp "$work/scale_fit/fit.png" docs/scale_fit.png
cp "$work/reconstruct/reconstruct.png" docs/reconstruct.png
cp "$work/regress_lines.png" docs/regress_lines.png
echo "docs/: templates.png demo_fits.png demo_body.png eval_fit.png animate_frames.png sim_skirt.png scale_points.png scale_fit.png reconstruct.png regress_lines.png regenerated"
