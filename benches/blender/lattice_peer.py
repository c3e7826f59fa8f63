# Times Blender's Lattice modifier on an OBJ, for benches/blender-peer.sh.
# Usage: blender -b --python lattice_peer.py -- MESH.obj LATTICE.json REPEATS
# The lattice's "basis" (crusher's name) sets Blender's interpolation on every axis; Blender
# has no Bezier lattice, so "bezier" (or none) keeps Blender's default, B-spline.
# Prints one JSON line: the median depsgraph update with the modifier on and off (seconds),
# measured interleaved, and the median of each pair's difference.
import json
import statistics
import sys
import time

import bpy

mesh_path, lattice_path, repeats = sys.argv[sys.argv.index("--") + 1:][:3]
repeats = int(repeats)
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=mesh_path, forward_axis="NEGATIVE_Z", up_axis="Y")
target = bpy.context.selected_objects[0]
# The importer converts OBJ's Y-up to Blender's Z-up: read the bounds it produced.
coords = [v.co for v in target.data.vertices]
low = [min(c[i] for c in coords) for i in range(3)]
high = [max(c[i] for c in coords) for i in range(3)]
size = [max(h - l, 1e-6) for l, h in zip(low, high)]

with open(lattice_path) as f:
    spec = json.load(f)
nx, ny, nz = spec["dims"]
lattice = bpy.data.lattices.new("crusher")
lattice.points_u, lattice.points_v, lattice.points_w = nx, ny, nz
TYPES = {"bspline": "KEY_BSPLINE", "linear": "KEY_LINEAR", "catmull-rom": "KEY_CATMULL_ROM",
         "cardinal": "KEY_CARDINAL", "bezier": "KEY_BSPLINE"}
interpolation = TYPES[spec.get("basis", "bezier")]
lattice.interpolation_type_u = lattice.interpolation_type_v = interpolation
lattice.interpolation_type_w = interpolation
lattice_object = bpy.data.objects.new("crusher", lattice)
bpy.context.scene.collection.objects.link(lattice_object)
lattice_object.location = [(l + h) / 2 for l, h in zip(low, high)]
lattice_object.scale = size
# crusher's CV order (x fastest, then y, then z) in Blender's frame (x, -z, y), as local
# offsets of the unit lattice.
for index, point in enumerate(lattice.points):
    if index < len(spec.get("cvs", [])):
        t = spec["cvs"][index].get("translate", [0, 0, 0])
        offset = (t[0], -t[2], t[1])
        point.co_deform = [c + o / s for c, o, s in zip(point.co, offset, size)]

modifier = target.modifiers.new("crusher", "LATTICE")
modifier.object = lattice_object
depsgraph = bpy.context.evaluated_depsgraph_get()


def update(enabled):
    modifier.show_viewport = enabled
    target.update_tag(refresh={"DATA"})
    start = time.perf_counter()
    depsgraph.update()
    target.evaluated_get(depsgraph).data.vertices[0].co  # force the evaluated mesh
    return time.perf_counter() - start


# The same warm-up as `crusher deform --repeat`: at least two updates, for at least 0.2 s.
warm_start = time.perf_counter()
runs = 0
while runs < 2 or time.perf_counter() - warm_start < 0.2:
    update(runs % 2 == 0)
    runs += 1
# On and off interleaved, so that drift in the machine's speed falls on both alike.
with_modifier, without_modifier = [], []
for _ in range(repeats):
    with_modifier.append(update(True))
    without_modifier.append(update(False))

print(json.dumps({
    "vertices": len(coords),
    "with_modifier": statistics.median(with_modifier),
    "without_modifier": statistics.median(without_modifier),
    # Each update with the modifier against the one without it next to it: the modifier's own
    # cost, robust to the update's drift (the update itself is 100x the modifier at 1M).
    "modifier_paired": statistics.median(a - b for a, b in zip(with_modifier, without_modifier)),
    "threads": bpy.app.build_options and __import__("os").cpu_count(),
    "blender": bpy.app.version_string,
    "interpolation": interpolation,
}))
