"""Blender's cloth on a `darts animate` problem, and the same measures for Blender's and darts' frames.

Set-up, once, from the repository root (Blender 5.0.1 as a Python module, about 1 GB, CPython 3.11;
libigl 2.6.3 supplies the signed distance, `igl.signed_distance` with pseudonormal signs):

    python3.11 -m venv bench/.venv-blender        # git-ignored
    bench/.venv-blender/bin/pip install bpy==5.0.1 numpy libigl

A problem: the clip is 120 fps, so source frames 1..241 are 2 s, 48 output frames at 24 fps. Start
at source frame 1: frame 0 of CMU's 01_01 is a T-pose calibration frame, 0.78 m of body motion away
from frame 1, a jump no simulator can follow in 1/24 s.

    target/release/darts animate --category skirt --motion data/motion/01_01.bvh --fps 24 --frames 1..241 -o /tmp/anim_skirt

Run (SIM_DIR holds darts' simulated `frames/garment_NNNN.obj` and optionally `report.json`):

    bench/.venv-blender/bin/python bench/blender_cloth.py /tmp/anim_skirt [--darts SIM_DIR]
        [--quality 5] [--json OUT.json] [--export BLENDER_DIR]

The scene: an empty factory scene at 1/frame_time fps, frames 0..frames-1. The garment starts from
frame 0's skinned garment (the clip's first frame is not the rest pose); one shape key per frame
(value 1 at its frame, 0 at the neighbours) moves it, so the vertex group "pin" (simulation.json's
pinned vertices, weight 1, `vertex_group_mass`) follows the skinned garment. The cloth modifier is
at Blender's defaults (mass 0.3 kg per vertex, tension/compression 15, shear 5, bending 0.5, air
damping 1, self-collision off) except:
  - quality = --quality (5 is Blender's default);
  - cloth collision distance and the body's outer thickness = --collision-mm each (2.5 mm: Blender
    triggers a contact at their sum, 5 mm, darts' clearance; Blender's defaults are 15 and 20 mm);
  - the spring rest lengths come from garment_rest.obj (a "rest" shape key, `rest_shape_key`, read
    only behind a pass-through Geometry Nodes modifier, see `passthrough_modifier`), the rest the
    stretch measure uses, not from frame 0 (--rest frame0 restores Blender's default);
  - the speed multiplier `time_scale` = frame_time / sqrt(0.001 s^2): Blender's cloth ignores the
    scene's frame rate and scales gravity by 0.001 per frame^2, so one frame is sqrt(0.001) s =
    31.6 ms of cloth time at the default 1 (a free fall at 24 fps drops 0.58 of g t^2/2);
    --time-scale 1 restores Blender's default. It is rounded to quality x a multiple of 2^-16
    (see `build_scene`), else pinned vertices overshoot at some qualities.
The body is frame 0's body with one shape key per frame the same way, and a COLLISION modifier.

Measures, one function (`measure_frame`) for every simulator's frames, in darts units: worst stretch
= max over garment_rest.obj's unique polygon edges of length / rest length; vertices inside the
body (signed distance < 0 to that frame's body, all garment vertices, pinned ones too) and the
deepest of them (mm). Frame 0 is the skinned garment for every simulator, so the worst stretch is
given over all frames and over frames 1.. too. Times: `scene.frame_set(f)` per frame
(time.perf_counter); frame 0 only builds the cloth, so ms statistics are over frames 1.. (darts'
too: report.json's frames[i].ms or .seconds, i = 0.., or 1.. when it lists one frame fewer).
"""

import argparse
import json
import math
import pathlib
import statistics
import sys
import time

import numpy as np

MM_PER_DM = 100.0


# ---------------------------------------------------------------- files, units

def read_obj(path):
    """(V f64[n,3], polygons: list of vertex-id tuples) of an OBJ's `v` and `f` lines."""
    verts, polys = [], []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(t) for t in line.split()[1:4]])
            elif line.startswith("f "):
                ids = [int(t.split("/")[0]) for t in line.split()[1:]]
                polys.append(tuple(i - 1 if i > 0 else len(verts) + i for i in ids))
    return np.asarray(verts, dtype=np.float64), polys


def read_obj_positions(path):
    """The `v` lines of an OBJ only."""
    return read_obj(path)[0]


def write_obj(path, V, polys):
    with open(path, "w") as f:
        f.write("".join(f"v {x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in V))
        f.write("".join("f " + " ".join(str(i + 1) for i in p) + "\n" for p in polys))


def triangles(polys):
    """Fan triangulation of polygons, i64[m,3]."""
    return np.array([(p[0], p[k], p[k + 1]) for p in polys for k in range(1, len(p) - 1)], dtype=np.int64)


def unique_edges(polys):
    """The polygons' boundary edges, each once, i64[k,2] with a < b."""
    e = {(min(a, b), max(a, b)) for p in polys for a, b in zip(p, p[1:] + p[:1])}
    return np.array(sorted(e), dtype=np.int64)


def darts_to_blender(P):
    """Decimetres Y up -> metres Z up: (x, y, z) -> 0.1 (x, -z, y)."""
    P = np.asarray(P, dtype=np.float64)
    return 0.1 * np.stack([P[:, 0], -P[:, 2], P[:, 1]], axis=1)


def blender_to_darts(P):
    """Metres Z up -> decimetres Y up: (x, y, z) -> 10 (x, z, -y)."""
    P = np.asarray(P, dtype=np.float64)
    return 10.0 * np.stack([P[:, 0], P[:, 2], -P[:, 1]], axis=1)


def load_problem(anim_dir):
    """simulation.json and the meshes of a `darts animate` folder."""
    d = pathlib.Path(anim_dir)
    sim = json.loads((d / "simulation.json").read_text())
    n = sim["frames"]
    rest, polys = read_obj(d / sim["garment_rest"])
    body_rest, body_polys = read_obj(d / sim["collision_body"]["rest"])
    frame_path = lambda pattern, f: d / pattern.replace("{frame:04}", f"{f:04d}")
    garment = [read_obj_positions(frame_path(sim["garment_frames"], f)) for f in range(n)]
    body = [read_obj_positions(frame_path(sim["collision_body"]["frames"], f)) for f in range(n)]
    for f in range(n):
        if garment[f].shape != rest.shape or body[f].shape != body_rest.shape:
            sys.exit(f"frame {f}: vertex counts differ from the rest meshes")
    edges = unique_edges(polys)
    return {
        "dir": str(d), "sim": sim, "frames": n, "frame_time": sim["frame_time"],
        "rest": rest, "polys": polys, "edges": edges,
        "rest_len": np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1),
        "pinned_edges": np.isin(edges, sim["pinned"]["vertices"]).all(axis=1),
        "garment": garment, "body": body, "body_polys": body_polys, "body_tris": triangles(body_polys),
        "pinned": list(sim["pinned"]["vertices"]),
    }


# ---------------------------------------------------------------- measures

def measure_frame(P, problem, f):
    """Of garment positions P (dm): the worst stretch (ratio; of edges between two pinned vertices too, a
    floor that the pins impose on every simulator), the vertices inside frame f's body, the deepest (mm)."""
    import igl

    e = problem["edges"]
    ratio = np.linalg.norm(P[e[:, 0]] - P[e[:, 1]], axis=1) / problem["rest_len"]
    S, _, _, _ = igl.signed_distance(np.ascontiguousarray(P, dtype=np.float64), problem["body"][f],
                                     problem["body_tris"], sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
    inside = S < 0
    return {
        "stretch": float(ratio.max()),
        "compression": float(ratio.min()),
        "pinned_stretch": float(ratio[problem["pinned_edges"]].max()) if problem["pinned_edges"].any() else 1.0,
        "inside": int(inside.sum()),
        "depth_mm": float(-S[inside].min() * MM_PER_DM) if inside.any() else 0.0,
    }


def summarize(per_frame, ms):
    """A simulator's figures over all frames; ms over frames 1.. (None where absent)."""
    stepped = [m for m in ms[1:] if m is not None] if ms else []
    return {
        "median_ms": statistics.median(stepped) if stepped else None,
        "mean_ms": statistics.fmean(stepped) if stepped else None,
        "max_ms": max(stepped) if stepped else None,
        "worst_stretch_pct": 100.0 * (max(m["stretch"] for m in per_frame) - 1.0),
        "worst_stretch_after_0_pct": (100.0 * (max(m["stretch"] for m in per_frame[1:]) - 1.0)
                                      if len(per_frame) > 1 else None),
        "median_frame_stretch_pct": 100.0 * (statistics.median(m["stretch"] for m in per_frame) - 1.0),
        "pinned_edges_worst_stretch_pct": 100.0 * (max(m["pinned_stretch"] for m in per_frame) - 1.0),
        "worst_compression_pct": 100.0 * (1.0 - min(m["compression"] for m in per_frame)),
        "max_inside": max(m["inside"] for m in per_frame),
        "deepest_mm": max(m["depth_mm"] for m in per_frame),
    }


# ---------------------------------------------------------------- Blender

def new_object(bpy, name, V_blender, polys):
    me = bpy.data.meshes.new(name)
    me.from_pydata(V_blender.tolist(), [], [list(p) for p in polys])
    me.update()
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def add_shape_key(ob, name, V_blender):
    kb = ob.shape_key_add(name=name, from_mix=False)
    kb.data.foreach_set("co", V_blender.astype(np.float32).ravel())
    kb.value = 0.0
    return kb


def animate_with_shape_keys(ob, frames_blender):
    """A key per frame f: value 1 at f, 0 at f-1 and f+1 (linear), so frame f shows exactly frames_blender[f]."""
    ob.shape_key_add(name="Basis", from_mix=False)
    for f, V in enumerate(frames_blender):
        kb = add_shape_key(ob, f"frame_{f:04d}", V)
        for at, value in ((f - 1, 0.0), (f, 1.0), (f + 1, 0.0)):
            kb.value = value
            kb.keyframe_insert("value", frame=at)


def evaluated_positions(bpy, ob):
    """The evaluated mesh's vertex positions (object at the identity: world = local), f64[n,3]."""
    ob_eval = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ob_eval.to_mesh()
    co = np.empty(3 * len(me.vertices), dtype=np.float32)
    me.vertices.foreach_get("co", co)
    ob_eval.to_mesh_clear()
    return co.reshape(-1, 3).astype(np.float64)


def passthrough_modifier(bpy, ob):
    """A Geometry Nodes modifier that passes the mesh through. Blender 5.0.1 applies a leading run of
    deform-only modifiers without the CD_CLOTH_ORCO layer, so a cloth modifier first on the stack
    ignores `rest_shape_key` silently; after a constructive modifier (this one) it reads it."""
    ng = bpy.data.node_groups.new("passthrough", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    ng.links.new(ng.nodes.new("NodeGroupInput").outputs[0], ng.nodes.new("NodeGroupOutput").inputs[0])
    ob.modifiers.new("passthrough", "NODES").node_group = ng


def build_scene(bpy, problem, args):
    """The garment with its cloth, the body with its collision, animated: (scene, garment, cloth, settings)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.edit.keyframe_new_interpolation_type = "LINEAR"
    scene = bpy.context.scene
    n, fps = problem["frames"], 1.0 / problem["frame_time"]
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    scene.frame_start, scene.frame_end = 0, n - 1

    body = new_object(bpy, "body", darts_to_blender(problem["body"][0]), problem["body_polys"])
    animate_with_shape_keys(body, [darts_to_blender(V) for V in problem["body"]])
    body.modifiers.new("Collision", "COLLISION")
    body.collision.thickness_outer = args.collision_mm / 1000.0

    garment = new_object(bpy, "garment", darts_to_blender(problem["garment"][0]), problem["polys"])
    animate_with_shape_keys(garment, [darts_to_blender(V) for V in problem["garment"]])
    pin = garment.vertex_groups.new(name="pin")
    pin.add(problem["pinned"], 1.0, "REPLACE")
    if args.rest == "rest":
        passthrough_modifier(bpy, garment)
    cloth = garment.modifiers.new("Cloth", "CLOTH")
    s, c = cloth.settings, cloth.collision_settings
    s.quality = args.quality
    s.vertex_group_mass = "pin"
    if args.rest == "rest":
        s.rest_shape_key = add_shape_key(garment, "rest", darts_to_blender(problem["rest"]))
    # Blender sums `time_scale / quality` in float32 until it reaches time_scale; a sum that falls short
    # runs one substep more, and the pinned vertices, interpolated by (step + dt) / time_scale, overshoot
    # by 1/quality of their motion (9 mm on the skirt at quality 10). A multiple of 2^-16 sums exactly.
    ts = problem["frame_time"] / math.sqrt(0.001) if args.time_scale is None else args.time_scale
    s.time_scale = args.quality * round(ts / args.quality * 65536) / 65536
    c.distance_min = args.collision_mm / 1000.0
    c.use_self_collision = False
    cloth.point_cache.frame_start, cloth.point_cache.frame_end = 0, n - 1

    settings = {
        "blender": bpy.app.version_string, "fps": scene.render.fps / scene.render.fps_base,
        "rest_lengths_from": "garment_rest.obj" if args.rest == "rest" else "frame 0",
        "pinned_vertices": len(problem["pinned"]), "time_scale_before_rounding": ts,
        "body_thickness_outer_m": body.collision.thickness_outer,
        "body_thickness_inner_m": body.collision.thickness_inner,
        "body_cloth_friction": body.collision.cloth_friction, "body_damping": body.collision.damping,
        "scene_gravity": list(scene.gravity), "use_gravity": scene.use_gravity,
        "signed_distance": "libigl igl.signed_distance, pseudonormal sign",
    }
    for k in ("quality", "time_scale", "mass", "air_damping", "pin_stiffness", "tension_stiffness",
              "compression_stiffness", "shear_stiffness", "bending_stiffness", "tension_damping",
              "compression_damping", "shear_damping", "bending_damping", "bending_model", "use_dynamic_mesh",
              "use_sewing_springs", "use_internal_springs", "use_pressure"):
        v = getattr(s, k)
        settings["cloth_" + k] = round(v, 6) if isinstance(v, float) else v
    for k in ("use_collision", "distance_min", "collision_quality", "friction", "damping", "impulse_clamp",
              "use_self_collision"):
        v = getattr(c, k)
        settings["collision_" + k] = round(v, 6) if isinstance(v, float) else v
    return scene, garment, cloth, settings


def step_frames(bpy, scene, n, garment=None):
    """frame_set(0..n-1) in order: the ms of each, and the garment per frame (darts units) if given."""
    frames, ms = [], []
    for f in range(n):
        t = time.perf_counter()
        scene.frame_set(f)
        ms.append(1000.0 * (time.perf_counter() - t))
        if garment is not None:
            frames.append(blender_to_darts(evaluated_positions(bpy, garment)))
    return frames, ms


def run_blender(problem, args):
    import bpy

    scene, garment, cloth, settings = build_scene(bpy, problem, args)
    frames, ms = step_frames(bpy, scene, problem["frames"], garment)
    pinned = problem["pinned"]
    pin_dev = max(float(np.abs(P[pinned] - G[pinned]).max()) for P, G in zip(frames, problem["garment"])) \
        if pinned else 0.0
    settings["pinned_max_deviation_mm"] = pin_dev * MM_PER_DM
    cloth.show_viewport = False  # the scene without the cloth: shape keys, the collision modifier, the depsgraph
    _, overhead = step_frames(bpy, scene, problem["frames"])
    settings["scene_without_cloth_median_ms"] = statistics.median(overhead[1:]) if len(overhead) > 1 else None
    return frames, ms, settings


# ---------------------------------------------------------------- darts, output

def read_darts(sim_dir, problem):
    """darts' frames (those present of 0..frames-1) and their ms from report.json (None if absent)."""
    d = pathlib.Path(sim_dir)
    frames = []
    for f in range(problem["frames"]):
        p = d / "frames" / f"garment_{f:04d}.obj"
        if not p.exists():
            break
        frames.append(read_obj_positions(p))
        if frames[-1].shape != problem["rest"].shape:
            sys.exit(f"{p}: {len(frames[-1])} vertices, garment_rest.obj has {len(problem['rest'])}")
    if not frames:
        sys.exit(f"{d}/frames/garment_0000.obj: not found")
    ms = None
    report = d / "report.json"
    if report.exists():
        entries = json.loads(report.read_text()).get("frames", [])
        ms = [e["ms"] if "ms" in e else 1000.0 * e["seconds"] if "seconds" in e else None for e in entries]
        if len(ms) == len(frames) - 1:  # frames 1.. only
            ms = [None] + ms
    return frames, ms


def fmt(v, spec):
    return "n/a" if v is None else format(v, spec)


def print_table(results):
    names = list(results)
    rows = [("median ms/frame", "median_ms", ".1f"), ("max ms/frame", "max_ms", ".1f"),
            ("worst stretch %", "worst_stretch_pct", ".2f"),
            ("worst stretch %, frames 1..", "worst_stretch_after_0_pct", ".2f"),
            ("median frame's stretch %", "median_frame_stretch_pct", ".2f"),
            ("worst stretch %, pinned edges", "pinned_edges_worst_stretch_pct", ".2f"),
            ("max vertices inside", "max_inside", "d"),
            ("deepest penetration mm", "deepest_mm", ".2f")]
    print(f"{'':28}" + "".join(f"{n:>12}" for n in names))
    for label, key, spec in rows:
        print(f"{label:28}" + "".join(f"{fmt(results[n]['summary'][key], spec):>12}" for n in names))
    if "darts" in results and results["darts"]["summary"]["median_ms"]:
        ratio = results["Blender"]["summary"]["median_ms"] / results["darts"]["summary"]["median_ms"]
        print(f"{'Blender ms / darts ms':28}{ratio:>12.2f}  (medians)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("anim_dir", help="a `darts animate` output folder")
    ap.add_argument("--darts", metavar="SIM_DIR", help="darts' simulation: frames/garment_NNNN.obj [, report.json]")
    ap.add_argument("--quality", type=int, default=5, help="cloth steps per frame (Blender's default 5)")
    ap.add_argument("--collision-mm", type=float, default=2.5,
                    help="cloth collision distance and body outer thickness, each (default 2.5)")
    ap.add_argument("--rest", choices=("rest", "frame0"), default="rest",
                    help="spring rest lengths from garment_rest.obj (default) or frame 0 (Blender's default)")
    ap.add_argument("--time-scale", type=float, default=None,
                    help="cloth speed multiplier (default frame_time/sqrt(0.001): physical time; Blender's is 1)")
    ap.add_argument("--json", metavar="OUT.json", help="write every figure, per frame too")
    ap.add_argument("--export", metavar="BLENDER_DIR",
                    help="write Blender's cloth as BLENDER_DIR/frames/garment_NNNN.obj (darts units) + report.json")
    args = ap.parse_args()
    if args.quality < 1 or args.collision_mm <= 0:
        ap.error("--quality must be >= 1 and --collision-mm > 0")

    problem = load_problem(args.anim_dir)
    n = problem["frames"]
    print(f"{problem['sim']['category']}: {n} frames at {1 / problem['frame_time']:g} fps, "
          f"{len(problem['rest'])} garment vertices ({len(problem['pinned'])} pinned), "
          f"{len(problem['body'][0])} body vertices", flush=True)
    frames, ms, settings = run_blender(problem, args)
    results = {}
    if args.darts:
        d_frames, d_ms = read_darts(args.darts, problem)
        if len(d_frames) < n:
            print(f"darts: only frames 0..{len(d_frames) - 1} of {n} found", file=sys.stderr)
        per = [measure_frame(P, problem, f) for f, P in enumerate(d_frames)]
        for m, t in zip(per, d_ms or []):
            m["ms"] = t
        results["darts"] = {"dir": args.darts, "frames": per, "summary": summarize(per, d_ms)}
    per = [dict(measure_frame(P, problem, f), ms=t) for f, (P, t) in enumerate(zip(frames, ms))]
    results["Blender"] = {"settings": settings, "frames": per, "summary": summarize(per, ms)}
    results["Blender"]["summary"]["build_ms"] = ms[0]
    print(f"Blender {settings['blender']}: quality {args.quality}, time_scale {settings['cloth_time_scale']:.4f}, "
          f"frame 0 (cloth build) {ms[0]:.1f} ms, scene without cloth "
          f"{fmt(settings['scene_without_cloth_median_ms'], '.1f')} ms/frame, pinned vertices off the skinned "
          f"garment by {settings['pinned_max_deviation_mm']:.3f} mm at most")
    print_table(results)

    if args.export:
        out = pathlib.Path(args.export)
        (out / "frames").mkdir(parents=True, exist_ok=True)
        for f, P in enumerate(frames):
            write_obj(out / "frames" / f"garment_{f:04d}.obj", P, problem["polys"])
        (out / "report.json").write_text(json.dumps({"frames": [{"ms": t} for t in ms]}, indent=1))
        print(f"wrote {out}/frames/garment_0000..{n - 1:04d}.obj")
    if args.json:
        doc = {"anim_dir": problem["dir"], "category": problem["sim"]["category"], "frames": n,
               "frame_time": problem["frame_time"], "garment_vertices": len(problem["rest"]),
               "garment_edges": len(problem["edges"]), "body_vertices": len(problem["body"][0]),
               "results": results}
        if "darts" in results and results["darts"]["summary"]["median_ms"]:
            doc["blender_over_darts_ms"] = (results["Blender"]["summary"]["median_ms"]
                                            / results["darts"]["summary"]["median_ms"])
        pathlib.Path(args.json).write_text(json.dumps(doc, indent=1))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
