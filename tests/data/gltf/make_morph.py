"""Writes morph-cylinder.gltf: RiggedSimple (CC BY 4.0, Cesium) with two morph targets on its
cylinder and a LINEAR weights animation, for crusher's morph-layer tests.

Target 0 bulges the middle of the cylinder outwards (POSITION and NORMAL offsets); target 1
pushes its upper half sideways. mesh.weights = [0.25, 0]; animation 0 gains a weights channel
on the cylinder's node: target 0 from 0.25 to 1 and back, target 1 from 0 to 0.6.

Run from the repository root: python3 tests/data/gltf/make_morph.py
"""
import base64
import json
import math
import struct

SOURCE = "assets/models/gltf/RiggedSimple.gltf"
OUT = "tests/data/gltf/morph-cylinder.gltf"

with open(SOURCE) as f:
    doc = json.load(f)


def buffer_bytes(i):
    return base64.b64decode(doc["buffers"][i]["uri"].split(";base64,")[1])


def read_vec3(accessor):
    a = doc["accessors"][accessor]
    view = doc["bufferViews"][a["bufferView"]]
    data = buffer_bytes(view["buffer"])
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    stride = view.get("byteStride", 12)
    return [struct.unpack_from("<3f", data, start + i * stride) for i in range(a["count"])]


primitive = doc["meshes"][0]["primitives"][0]
positions = read_vec3(primitive["attributes"]["POSITION"])
zs = [p[2] for p in positions]
lo, hi = min(zs), max(zs)

bulge, bulge_n, lean = [], [], []
for x, y, z in positions:
    s = (z - lo) / (hi - lo)
    hump = math.sin(math.pi * s) ** 2
    bulge.append((0.35 * x * hump, 0.35 * y * hump, 0.0))
    bulge_n.append((0.1 * x * hump, 0.1 * y * hump, 0.0))
    lean.append((0.6 * max(0.0, s - 0.5), 0.0, 0.0))

blob = bytearray()
views, accessors = [], []


def add_floats(values, kind, width):
    while len(blob) % 4:
        blob.append(0)
    offset = len(blob)
    flat = [c for v in values for c in (v if width > 1 else (v,))]
    blob.extend(struct.pack("<%df" % len(flat), *flat))
    views.append({"buffer": len(doc["buffers"]), "byteOffset": offset, "byteLength": 4 * len(flat)})
    rows = [flat[i:i + width] for i in range(0, len(flat), width)]
    accessors.append({
        "bufferView": len(doc["bufferViews"]) + len(views) - 1,
        "componentType": 5126,
        "count": len(rows),
        "type": kind,
        "min": [min(r[c] for r in rows) for c in range(width)],
        "max": [max(r[c] for r in rows) for c in range(width)],
    })
    return len(doc["accessors"]) + len(accessors) - 1


t0 = add_floats(bulge, "VEC3", 3)
n0 = add_floats(bulge_n, "VEC3", 3)
t1 = add_floats(lean, "VEC3", 3)
times = [0.0, 0.8, 1.6, 2.0]
weights = [0.25, 0.0, 1.0, 0.3, 0.25, 0.6, 0.5, 0.6]
time_accessor = add_floats(times, "SCALAR", 1)
weight_accessor = add_floats(weights, "SCALAR", 1)

primitive["targets"] = [{"POSITION": t0, "NORMAL": n0}, {"POSITION": t1}]
doc["meshes"][0]["weights"] = [0.25, 0.0]
doc["bufferViews"].extend(views)
doc["accessors"].extend(accessors)
doc["buffers"].append({
    "byteLength": len(blob),
    "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode(),
})
node = next(i for i, n in enumerate(doc["nodes"]) if n.get("mesh") == 0)
animation = doc["animations"][0]
animation["samplers"].append({"input": time_accessor, "output": weight_accessor, "interpolation": "LINEAR"})
animation["channels"].append({"sampler": len(animation["samplers"]) - 1, "target": {"node": node, "path": "weights"}})
doc["asset"]["extras"] = {"crusher": "RiggedSimple with two morph targets (tests/data/gltf/make_morph.py)"}

with open(OUT, "w") as f:
    json.dump(doc, f, indent=1)
