"""Writes figure-6-influences.gltf: RiggedFigure (CC BY 4.0, Cesium) with JOINTS_1/WEIGHTS_1,
so that its vertices follow up to six joints (crusher's tests of more than four influences).

Every vertex keeps its four JOINTS_0 weights scaled by 0.7 and gains two more joints, the next
two in the skin's joint list after its first that it does not already use, at 0.2 and 0.1
(sums stay 1).

Run from the repository root: python3 tests/data/gltf/make_many_influences.py
"""
import base64
import json
import struct

SOURCE = "assets/models/gltf/RiggedFigure.gltf"
OUT = "tests/data/gltf/figure-6-influences.gltf"

with open(SOURCE) as f:
    doc = json.load(f)


def buffer_bytes(i):
    return base64.b64decode(doc["buffers"][i]["uri"].split(";base64,")[1])


def read(accessor, fmt, width):
    a = doc["accessors"][accessor]
    view = doc["bufferViews"][a["bufferView"]]
    data = buffer_bytes(view["buffer"])
    size = struct.calcsize("<" + fmt)
    stride = view.get("byteStride", size * width)
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    return [struct.unpack_from("<%d%s" % (width, fmt), data, start + i * stride) for i in range(a["count"])]


primitive = doc["meshes"][0]["primitives"][0]
joints = read(primitive["attributes"]["JOINTS_0"], "H", 4)
weights = read(primitive["attributes"]["WEIGHTS_0"], "f", 4)
count = len(doc["skins"][0]["joints"])

new_w0, new_j1, new_w1 = [], [], []
for j, w in zip(joints, weights):
    used = {jj for jj, ww in zip(j, w) if ww > 0}
    extra = [k % count for k in range(j[0] + 1, j[0] + 1 + count) if k % count not in used][:2]
    new_w0.append(tuple(0.7 * x for x in w))
    new_j1.append((extra[0], extra[1], 0, 0))
    new_w1.append((0.2, 0.1, 0.0, 0.0))

blob = bytearray()
for row in new_w0:
    blob += struct.pack("<4f", *row)
w0_offset, w0_len = 0, len(blob)
j1_offset = len(blob)
for row in new_j1:
    blob += struct.pack("<4H", *row)
w1_offset = len(blob)
for row in new_w1:
    blob += struct.pack("<4f", *row)
buffer = len(doc["buffers"])
doc["buffers"].append({
    "byteLength": len(blob),
    "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode(),
})


def add(offset, length, component, kind, rows):
    doc["bufferViews"].append({"buffer": buffer, "byteOffset": offset, "byteLength": length})
    doc["accessors"].append({"bufferView": len(doc["bufferViews"]) - 1, "componentType": component,
                             "count": rows, "type": kind})
    return len(doc["accessors"]) - 1


n = len(joints)
primitive["attributes"]["WEIGHTS_0"] = add(w0_offset, w0_len, 5126, "VEC4", n)
primitive["attributes"]["JOINTS_1"] = add(j1_offset, 8 * n, 5123, "VEC4", n)
primitive["attributes"]["WEIGHTS_1"] = add(w1_offset, 16 * n, 5126, "VEC4", n)
doc["asset"]["extras"] = {"crusher": "RiggedFigure with six joints a vertex (tests/data/gltf/make_many_influences.py)"}

with open(OUT, "w") as f:
    json.dump(doc, f, indent=1)
