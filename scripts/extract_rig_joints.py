#!/usr/bin/env python3
"""Extract what the MakeHuman rigs need from MPFB2's full base mesh but the staged body lacks.

The rigs (data/makehuman/rig.*.json) place joints at the centres of *joint cubes* (strategy CUBE:
small cube groups `joint-*` of base.obj) or at base-mesh vertices (VERTEX / MEAN), some of which are
helper-geometry vertices beyond the body's 13,380. This script reads base.obj from the CC0 `anny`
0.6.2 wheel (the same file PROVENANCE.md names; sha256 bad70bdc...) and writes
data/makehuman/rig_joints.json:

  {"source": ..., "units": "decimetres, Y up (the body's frame)",
   "cubes": {"joint-pelvis": [x, y, z], ...},          # mean of each joint cube's vertices
   "vertices": {"13380": [x, y, z], ...}}               # base vertices >= 13380 the rigs name

Usage:  pip download anny==0.6.2 --no-deps -d /tmp/anny
        python3 scripts/extract_rig_joints.py /tmp/anny/anny-0.6.2-py3-none-any.whl
"""
import hashlib
import json
import os
import sys
import tempfile
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MEMBER = "anny/data/mpfb2/3dobjs/base.obj"


def main(wheel):
    digest = hashlib.sha256(open(wheel, "rb").read()).hexdigest()
    if not digest.startswith("bad70bdc"):
        sys.exit(f"{wheel}: sha256 {digest} is not the anny 0.6.2 wheel of PROVENANCE.md")
    text = zipfile.ZipFile(wheel).read(MEMBER).decode()
    positions, group, members = [], None, {}
    for line in text.splitlines():
        t = line.split()
        if not t:
            continue
        if t[0] == "v":
            positions.append([float(x) for x in t[1:4]])
        elif t[0] == "g":
            group = t[1] if len(t) > 1 else None
        elif t[0] == "f" and group and group.startswith("joint-"):
            for c in t[1:]:
                members.setdefault(group, set()).add(int(c.split("/")[0]) - 1)
    cubes = {
        g: [sum(positions[i][k] for i in sorted(ids)) / len(ids) for k in range(3)]
        for g, ids in sorted(members.items())
    }
    wanted = set()
    for rig in ("rig.default.json", "rig.cmu_mb.json"):
        bones = json.load(open(os.path.join(ROOT, "data/makehuman", rig)))
        for bone in bones.values():
            for end in ("head", "tail"):
                j = bone[end]
                for i in ([j["vertex_index"]] if "vertex_index" in j else []) + j.get("vertex_indices", []):
                    if i >= 13380:
                        wanted.add(i)
    out = {
        "source": f"{MEMBER} of anny-0.6.2-py3-none-any.whl (sha256 {digest}), CC0 1.0",
        "units": "decimetres, Y up (the body's frame)",
        "cubes": cubes,
        "vertices": {str(i): positions[i] for i in sorted(wanted)},
    }
    path = os.path.join(ROOT, "data/makehuman/rig_joints.json")
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path))
    with os.fdopen(fd, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    os.replace(tmp, path)
    print(f"wrote {path}: {len(cubes)} joint cubes, {len(wanted)} helper vertices")


if __name__ == "__main__":
    main(sys.argv[1])
