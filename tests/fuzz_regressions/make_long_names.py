"""Writes target_lines_name_100kB.json: a target-line file whose second line is named by 100,000
bytes of text and has one point, so that its error (too few points) would echo the whole name."""

import json
from pathlib import Path

here = Path(__file__).resolve().parent
name = "x" * 100_000
lines = {
    "lines": [
        {"name": "waist", "points": [[1.0, 9.0, 0.0], [0.0, 9.0, 1.0], [-1.0, 9.0, 0.0]], "closed": True},
        {"name": name, "points": [[1.0, 5.0, 0.0]], "closed": True},
    ]
}
(here / "target_lines_name_100kB.json").write_text(json.dumps(lines) + "\n")
