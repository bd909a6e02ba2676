"""Blender reads darts' point cache (.pc2) and glTF (.glb) as the frames darts wrote.

Set-up: the venv of bench/blender_cloth.py (`python3.11 -m venv bench/.venv-blender &&
bench/.venv-blender/bin/pip install bpy==5.0.1 numpy libigl`). Run from the repository root:

    bench/.venv-blender/bin/python bench/blender_import_check.py SIM_DIR

SIM_DIR holds `frames/garment_NNNN.obj` (the reference, darts units: decimetres, Y up),
`garment_rest.obj` (else frames/garment_0000.obj gives the topology), `garment.pc2` and
`garment.glb`. Per format: import into an empty Blender scene, step the frames in order, read the
evaluated vertex positions in world space, map them back to darts' frame
((x, y, z)_blender -> 10 (x, z, -y)_darts) and compare with frames/garment_NNNN.obj, vertex by
vertex. Prints the largest deviation over all frames in mm and exits 1 if any format is above
--tolerance-mm (0.01) or cannot be read.

The mappings (found with this script; Blender 5.0.1):
  - .pc2: `wm.obj_import(forward_axis='NEGATIVE_Z', up_axis='Y', global_scale=0.1)` keeps the OBJ's
    vertex data and order as written and puts the axis change and the scale into the object's
    matrix (0.1 x a +90 degree rotation about X, i.e. (x, y, z) -> 0.1 (x, -z, y)). A MESH_CACHE
    modifier (cache_format 'PC2', time_mode 'FRAME', play_mode 'SCENE', frame_start 0,
    frame_scale 1, forward_axis 'POS_Y', up_axis 'POS_Z', flip_axis (False,)*3: the identity; the
    modifier has no scale) then writes darts' positions as they are into that local space, and
    scene frame f shows sample f (FRAME mode ignores the header's start_frame and sample_rate).
  - .glb: `import_scene.gltf` bakes glTF's Y up into the vertices ((x, y, z)_gltf -> (x, -z, y)),
    metres stay metres; the morph targets become shape keys keyed at time * fps, so the scene's
    fps is set from the file's animation times before the import.
"""

import argparse
import json
import pathlib
import struct
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from blender_cloth import blender_to_darts, read_obj, read_obj_positions  # noqa: E402

MM_PER_DM = 100.0


def reference(sim_dir):
    """(the rest OBJ's path, [frame positions in darts units])."""
    d = pathlib.Path(sim_dir)
    paths = sorted((d / "frames").glob("garment_[0-9][0-9][0-9][0-9].obj"))
    if not paths:
        sys.exit(f"{d}/frames/garment_NNNN.obj: none found")
    rest = d / "garment_rest.obj"
    return (rest if rest.exists() else paths[0]), [read_obj_positions(p) for p in paths]


def world_positions(bpy, ob):
    """The evaluated mesh's vertices in world space, f64[n,3]."""
    ob_eval = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ob_eval.to_mesh()
    co = np.empty(3 * len(me.vertices), dtype=np.float32)
    me.vertices.foreach_get("co", co)
    ob_eval.to_mesh_clear()
    M = np.array(ob_eval.matrix_world, dtype=np.float64)
    return co.reshape(-1, 3).astype(np.float64) @ M[:3, :3].T + M[:3, 3]


def compare(name, samples, frames):
    """Largest |sample - frame| in mm over all frames; diagnoses a count or order mismatch."""
    if len(samples) != len(frames):
        print(f"{name}: {len(samples)} frames in Blender, {len(frames)} OBJ frames")
        return None
    worst, at = 0.0, 0
    for f, (P, G) in enumerate(zip(samples, frames)):
        if P.shape != G.shape:
            print(f"{name}: frame {f} has {len(P)} vertices in Blender, {len(G)} in the OBJ")
            return None
        dev = float(np.abs(P - G).max()) * MM_PER_DM
        if dev > worst:
            worst, at = dev, f
    if worst > 1.0:  # a gross deviation: is it only the vertex order?
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(frames[at]).query(samples[at])
        print(f"{name}: frame {at} off by {worst:.3f} mm in vertex order; by nearest vertex "
              f"{dist.max() * MM_PER_DM:.3f} mm (a vertex order change if that is small)")
    return worst, at


def new_scene(bpy, fps, n):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    scene.frame_start, scene.frame_end = 0, max(0, n - 1)
    return scene


# ---------------------------------------------------------------- .pc2

def read_pc2_header(path):
    with open(path, "rb") as f:
        head = f.read(32)
    if len(head) != 32 or head[:12] != b"POINTCACHE2\0":
        raise ValueError(f"{path}: not a POINTCACHE2 file")
    version, points, start, rate, samples = struct.unpack("<iiffi", head[12:])
    size = pathlib.Path(path).stat().st_size
    if size != 32 + 12 * points * samples:
        raise ValueError(f"{path}: {size} bytes, the header says {32 + 12 * points * samples}")
    return {"version": version, "num_points": points, "start_frame": start, "sample_rate": rate,
            "num_samples": samples}


def check_pc2(bpy, path, rest_obj, frames):
    head = read_pc2_header(path)
    print(f"{path.name}: {head}")
    scene = new_scene(bpy, 24.0, head["num_samples"])
    bpy.ops.wm.obj_import(filepath=str(rest_obj), forward_axis="NEGATIVE_Z", up_axis="Y", global_scale=0.1,
                          use_split_objects=False, use_split_groups=False, validate_meshes=False)
    ob = bpy.context.selected_objects[0]
    # The importer must keep the OBJ's vertices in order for the cache to apply to the right vertices.
    local = np.empty(3 * len(ob.data.vertices), dtype=np.float32)
    ob.data.vertices.foreach_get("co", local)
    V, _ = read_obj(rest_obj)
    order = local.size == V.size and np.abs(local.reshape(-1, 3) - V).max() < 1e-5
    print(f"  OBJ import: {len(ob.data.vertices)} vertices ({len(V)} in the file), local = file positions in "
          f"file order: {bool(order)}; matrix_world rows "
          f"{np.round(np.array(ob.matrix_world, dtype=np.float64), 6)[:3, :3].tolist()}")
    if head["num_points"] != len(ob.data.vertices):
        print(f"pc2: {head['num_points']} points, the OBJ has {len(ob.data.vertices)} vertices")
        return None
    mc = ob.modifiers.new("MeshCache", "MESH_CACHE")
    mc.cache_format = "PC2"
    mc.filepath = str(path)
    mc.time_mode, mc.play_mode, mc.deform_mode = "FRAME", "SCENE", "OVERWRITE"
    mc.frame_start, mc.frame_scale = 0.0, 1.0
    mc.forward_axis, mc.up_axis, mc.flip_axis = "POS_Y", "POS_Z", (False, False, False)
    mc.interpolation = "NONE"
    samples = []
    for f in range(head["num_samples"]):
        scene.frame_set(f)
        samples.append(blender_to_darts(world_positions(bpy, ob)))
    return compare("pc2", samples, frames)


# ---------------------------------------------------------------- .glb

def glb_json(path):
    """The JSON chunk of a binary glTF."""
    data = pathlib.Path(path).read_bytes()
    magic, version, _ = struct.unpack_from("<III", data, 0)
    length, kind = struct.unpack_from("<II", data, 12)
    if magic != 0x46546C67 or kind != 0x4E4F534A:
        raise ValueError(f"{path}: not a binary glTF")
    return json.loads(data[20:20 + length])


def glb_times(doc):
    """The keyframe times (s) of the first `weights` channel, from its input accessor's count, min and max."""
    for anim in doc.get("animations", []):
        for ch in anim["channels"]:
            if ch["target"].get("path") == "weights":
                acc = doc["accessors"][anim["samplers"][ch["sampler"]]["input"]]
                n, t0, t1 = acc["count"], acc["min"][0], acc["max"][0]
                return np.linspace(t0, t1, n) if n > 1 else np.array([t0])
    raise ValueError("no animation channel on `weights`")


def check_glb(bpy, path, frames):
    doc = glb_json(path)
    times = glb_times(doc)
    targets = [len(p.get("targets", [])) for m in doc["meshes"] for p in m["primitives"]]
    dt = float(np.diff(times).mean()) if len(times) > 1 else 1.0
    print(f"{path.name}: {len(doc['meshes'])} mesh(es), morph targets per primitive {targets}, "
          f"{len(times)} keys {times[0]:g}..{times[-1]:g} s (every {dt:g} s)")
    scene = new_scene(bpy, 1.0 / dt, len(times))
    bpy.ops.import_scene.gltf(filepath=str(path))
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    if len(meshes) != 1:
        print(f"glb: {len(meshes)} mesh objects imported, expected 1")
        return None
    ob = meshes[0]
    key = ob.data.shape_keys
    action = key.animation_data.action if key and key.animation_data else None
    if action is None:
        print("glb: the import made no shape key animation")
        return None
    first = action.frame_range[0]
    print(f"  imported {len(ob.data.vertices)} vertices, {len(key.key_blocks) - 1} shape keys, action "
          f"{action.name!r} frames {tuple(action.frame_range)}")
    samples = []
    for t in times:
        frame = first + (t - times[0]) / dt
        scene.frame_set(int(np.floor(frame + 1e-6)), subframe=float(max(0.0, frame - np.floor(frame + 1e-6))))
        samples.append(blender_to_darts(world_positions(bpy, ob)))
    return compare("glb", samples, frames)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sim_dir", help="holds frames/garment_NNNN.obj, garment_rest.obj, garment.pc2, garment.glb")
    ap.add_argument("--tolerance-mm", type=float, default=0.01, help="largest deviation allowed (default 0.01)")
    args = ap.parse_args()
    import bpy

    d = pathlib.Path(args.sim_dir)
    rest_obj, frames = reference(d)
    print(f"{len(frames)} OBJ frames of {len(frames[0])} vertices; topology from {rest_obj.name}; "
          f"Blender {bpy.app.version_string}")
    ok = True
    for name, check in (("pc2", lambda p: check_pc2(bpy, p, rest_obj, frames)),
                        ("glb", lambda p: check_glb(bpy, p, frames))):
        path = d / f"garment.{name}"
        if not path.exists():
            print(f"{name}: {path} missing")
            ok = False
            continue
        try:
            result = check(path)
        except (ValueError, RuntimeError, KeyError) as e:
            print(f"{name}: {e}")
            result = None
        if result is None:
            ok = False
            continue
        worst, at = result
        good = worst <= args.tolerance_mm
        ok &= good
        print(f"{name}: max deviation {worst:.5f} mm over {len(frames)} frames (frame {at}) "
              f"{'<=' if good else '>'} {args.tolerance_mm} mm: {'ok' if good else 'FAIL'}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
