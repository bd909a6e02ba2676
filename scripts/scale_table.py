#!/usr/bin/env python3
"""Prints the README's SCALE table from the JSON tables of `darts scale eval`.

Usage: scale_table.py DIR, where DIR holds, per garment G, `G-grid.json` (`--sampling grid:4`)
and `G-adaptive.json` (`--sampling adaptive:N`), as `scripts/scale_all.sh` writes them. Each
cell is Chamfer-L2 (1e-4 m²) / normal difference (1e-1); a bold figure beats the undressed body
(sampled as the ground truth is) on that measure.
"""
import json
import sys
from pathlib import Path

GARMENTS = [
    "long-sleeve-dress", "short-sleeve-dress", "no-sleeve-dress",
    "long-sleeve-upper", "short-sleeve-upper", "no-sleeve-upper",
    "long-pants", "short-pants", "skirt",
]


def name(g):
    return " ".join(g.rsplit("-", 1))


def cell(m, body=None):
    c, n = m["chamfer"] * 1e4, m["normal"] * 10
    if body is None:
        return f"{c:.3f} / {n:.3f}"
    bold = lambda v, better: f"**{v:.3f}**" if better else f"{v:.3f}"
    return f"{bold(c, m['chamfer'] < body['chamfer'])} / {bold(n, m['normal'] < body['normal'])}"


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    root = Path(sys.argv[1])
    print("| garment | SCALE, 4 x 4 grid | SCALE, adaptive | undressed body "
          "| body at the grid's samples | skinned garment, no correction |")
    print("|---|---|---|---|---|---|")
    for g in GARMENTS:
        files = [root / f"{g}-grid.json", root / f"{g}-adaptive.json"]
        if not all(f.exists() for f in files):
            print(f"| {name(g)} | not measured | | | | |")
            continue
        grid, adaptive = (json.loads(f.read_text()) for f in files)
        body = grid["body"]
        print(f"| {name(g)} | {cell(grid['scale'], body)} "
              f"| {cell(adaptive['scale'], body)} | {cell(body)} "
              f"| {cell(grid['body_at_samples'])} | {cell(grid['skinned'])} |")


if __name__ == "__main__":
    main()
