"""Writes the broken glTF files of docs/ROBUSTNESS.md from the SimpleSkin sample.

Run from the repository root: python3 tests/bad-input/make_gltf.py
"""
import base64
import json
import struct

SOURCE = "assets/models/gltf/SimpleSkin.gltf"
OUT = "tests/bad-input/"


def load():
    with open(SOURCE) as f:
        return json.load(f)


def save(name, doc):
    with open(OUT + name, "w") as f:
        json.dump(doc, f)


def buffer_bytes(doc, i):
    return bytearray(base64.b64decode(doc["buffers"][i]["uri"].split(";base64,")[1]))


def set_buffer(doc, i, data):
    doc["buffers"][i]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(data)).decode()


# A buffer whose URI leaves the file's folder, and one that names no file.
doc = load()
doc["buffers"][0]["uri"] = "../outside.bin"
save("gltf-outside-uri.gltf", doc)
doc = load()
doc["buffers"][0]["uri"] = "missing.bin"
save("gltf-missing-uri.gltf", doc)

# An accessor that reads past its buffer view.
doc = load()
doc["accessors"][1]["count"] = 1000
save("gltf-accessor-range.gltf", doc)

# A skin with more joints than crusher's palette takes (300, all the same node).
doc = load()
doc["skins"][0]["joints"] = [1] * 300
save("gltf-many-joints.gltf", doc)

# NaN in an inverse bind matrix.
doc = load()
ibm = doc["accessors"][doc["skins"][0]["inverseBindMatrices"]]
view = doc["bufferViews"][ibm["bufferView"]]
data = buffer_bytes(doc, view["buffer"])
struct.pack_into("<f", data, view.get("byteOffset", 0) + ibm.get("byteOffset", 0), float("nan"))
set_buffer(doc, view["buffer"], data)
save("gltf-nan-bind.gltf", doc)

# An animation channel that targets a node the file does not have.
doc = load()
doc["animations"][0]["channels"][0]["target"]["node"] = 99
save("gltf-missing-node.gltf", doc)

# A GLB cut short: the whole sample as one binary file, then its first 100 bytes.
doc = load()
blob = bytearray()
offsets = []
for i in range(len(doc["buffers"])):
    while len(blob) % 8:
        blob.append(0)
    offsets.append(len(blob))
    blob += buffer_bytes(doc, i)
for view in doc["bufferViews"]:
    view["byteOffset"] = view.get("byteOffset", 0) + offsets[view["buffer"]]
    view["buffer"] = 0
while len(blob) % 4:
    blob.append(0)
doc["buffers"] = [{"byteLength": len(blob)}]
text = json.dumps(doc).encode()
while len(text) % 4:
    text += b" "
glb = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(blob))
glb += struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(blob), b"BIN\0") + bytes(blob)
with open(OUT + "gltf-truncated.glb", "wb") as f:
    f.write(glb[:100])
