"""Checks that Blender plays a `crusher animate --export` file as crusher baked it.

Run by hand (Blender 3.4.1; its glTF importer needs numpy, so give Blender's Python a path
that has it, e.g. CRUSHER_NUMPY_PATH=.../site-packages):

    blender -b --python tools/blender/check_export.py -- walk.gltf [FRAMES]

It imports the file, and at each Blender frame F (default: every 5th) compares the evaluated
mesh with the file's own frame at time F / fps (the base plus the morph target its STEP key
selects), read here from the file with json and struct. Prints the largest distance in parts
of the model's diagonal, per frame. Vertices are matched by position, so it works whatever
order Blender gives them in.
"""
import base64
import json
import math
import os
import struct
import sys

sys.path.extend(p for p in os.environ.get("CRUSHER_NUMPY_PATH", "").split(":") if p)
import bpy  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:]
path = args[0]

with open(path, "rb") as f:
    raw = f.read()
if raw[:4] == b"glTF":
    json_length = struct.unpack_from("<I", raw, 12)[0]
    doc = json.loads(raw[20:20 + json_length])
    bin_start = 20 + json_length + 8
    blob = raw[bin_start:]
else:
    doc = json.loads(raw)
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(";base64,")[1])


def accessor(i):
    a = doc["accessors"][i]
    view = doc["bufferViews"][a["bufferView"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    flat = struct.unpack_from("<%df" % (a["count"] * width), blob, start)
    return [flat[k * width:(k + 1) * width] for k in range(a["count"])]


primitive = doc["meshes"][0]["primitives"][0]
base = accessor(primitive["attributes"]["POSITION"])
targets = [accessor(t["POSITION"]) for t in primitive.get("targets", [])]
times = [t[0] for t in accessor(doc["animations"][0]["samplers"][0]["input"])] if targets else [0.0]
lo = [min(p[c] for p in base) for c in range(3)]
hi = [max(p[c] for p in base) for c in range(3)]
diagonal = math.dist(lo, hi)

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
obj = next(o for o in bpy.context.scene.objects if o.type == "MESH")
scene = bpy.context.scene
fps = scene.render.fps / scene.render.fps_base
last = int(math.ceil(times[-1] * fps))
frames = [int(f) for f in args[1].split(",")] if len(args) > 1 else list(range(0, last + 1, 5))

worst_all = 0.0
for frame in frames:
    scene.frame_set(frame)
    t = frame / fps
    key = max(k for k in range(len(times)) if times[k] <= t + 1e-6)
    expected = [
        tuple(b[c] + (targets[key - 1][v][c] if key > 0 else 0.0) for c in range(3))
        for v, b in enumerate(base)
    ]
    cell = diagonal * 1e-4
    grid = {}
    for p in expected:
        grid.setdefault(tuple(round(c / cell) for c in p), []).append(p)
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    world = obj.matrix_world
    worst = 0.0
    for v in mesh.vertices:
        w = world @ v.co
        p = (w.x, w.z, -w.y)  # the importer turns glTF's Y-up into Blender's Z-up
        key_cell = tuple(round(c / cell) for c in p)
        near = [
            q
            for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
            for q in grid.get((key_cell[0] + dx, key_cell[1] + dy, key_cell[2] + dz), [])
        ]
        distance = min((math.dist(p, q) for q in near), default=math.inf)
        worst = max(worst, distance / diagonal)
    evaluated.to_mesh_clear()
    worst_all = max(worst_all, worst)
    print(f"frame {frame} (t = {t:.4f} s, crusher frame {key}): worst {worst:.2e} of the diagonal")
print(f"RESULT {os.path.basename(path)}: {len(frames)} frames, {len(obj.data.shape_keys.key_blocks) if obj.data.shape_keys else 0} shape keys, worst {worst_all:.2e} of the diagonal")
