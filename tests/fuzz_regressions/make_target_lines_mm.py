"""Writes target_lines_mm.json: the bundled target lines (data/regress/lines.json, a long-sleeve
dress in decimetres) in millimetres, as a fit given lines in the wrong units would read them."""

import json
from pathlib import Path

here = Path(__file__).resolve().parent
lines = json.loads((here.parent.parent / "data" / "regress" / "lines.json").read_text())
for line in lines["lines"]:
    line["points"] = [[round(100.0 * c, 3) for c in p] for p in line["points"]]
    line.pop("vertices", None)
(here / "target_lines_mm.json").write_text(json.dumps(lines) + "\n")
