"""Reference deformations from Blender's own Lattice modifier, for tests/peers.rs.

Run by hand (Blender is not needed by the tests):

    blender --background --factory-startup --python tests/data/peers/blender_lattice.py -- tests/data/peers/blender

Each case builds a point cloud and a lattice object in a fresh scene, links the lattice to the
points' Lattice modifier *before* setting the point counts (so the points span a unit cube in
lattice space, fu = -0.5, du = 1/(n-1)), moves every lattice point by a seeded random amount,
evaluates the modifier and writes one JSON file: crusher's lattice file for the same lattice
(box, rotation, basis per axis, strength, outside rule, world-space CV moves), the points and
Blender's deformed points. Point (u, v, w) has index u + nu*(v + nv*w), crusher's CV order.
"""

import json
import math
import os
import random
import sys

import bpy
from mathutils import Euler, Matrix, Vector

TYPES = {
    "bspline": "KEY_BSPLINE",
    "linear": "KEY_LINEAR",
    "catmull-rom": "KEY_CATMULL_ROM",
    "cardinal": "KEY_CARDINAL",
}

CASES = [
    # name, dims, bases, location, rotation (degrees XYZ), scale, strength, use_outside, seed
    ("bspline-4x4x4", (4, 4, 4), ("bspline",) * 3, (0.5, 0.5, 0.5), (0, 0, 0), (1, 1, 1), 1.0, False, 1),
    ("linear-3x5x2-rotated", (3, 5, 2), ("linear",) * 3, (1, -2, 0.5), (30, -20, 45), (4, 2, 3), 1.0, False, 2),
    ("catmull-rom-5x4x6-rotated", (5, 4, 6), ("catmull-rom",) * 3, (-1, 0, 2), (10, 70, -35), (3, 5, 2.5), 1.0, False, 3),
    ("cardinal-4x4x4-rotated", (4, 4, 4), ("cardinal",) * 3, (0, 1, 0), (-40, 15, 5), (2, 2, 6), 1.0, False, 4),
    ("mixed-6x3x4", (6, 3, 4), ("bspline", "linear", "cardinal"), (0.2, 0.1, -0.3), (5, 10, 15), (3, 1.5, 2), 1.0, False, 5),
    ("bspline-12x6x10", (12, 6, 10), ("bspline",) * 3, (0, 0, 0), (0, 0, 30), (6, 3, 5), 1.0, False, 6),
    ("bspline-strength-outside-4x5x4", (4, 5, 4), ("bspline",) * 3, (0, 0, 1), (20, 0, -10), (2, 3, 2), 0.6, True, 7),
    ("linear-2x2x2-rotated", (2, 2, 2), ("linear",) * 3, (3, 0, 0), (45, 45, 0), (1, 2, 1), 1.0, False, 8),
    ("bspline-1x5x3-one-point", (1, 5, 3), ("bspline",) * 3, (0, 0, 0), (0, 25, 0), (2, 3, 1), 1.0, False, 9),
    ("mixed-40x3x2-long", (40, 3, 2), ("catmull-rom", "bspline", "linear"), (1, 1, 0), (0, 0, -15), (20, 2, 1), 1.0, False, 10),
]

POINTS = 300


def build(case):
    name, dims, bases, location, rotation, scale, strength, use_outside, seed = case
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rng = random.Random(seed)
    rot = Euler([math.radians(a) for a in rotation], "XYZ").to_quaternion()
    frame = Matrix.LocRotScale(Vector(location), rot, Vector(scale))
    # Points in a box 1.6 times the lattice's, so a good share lies outside it.
    points = []
    for _ in range(POINTS):
        q = Vector([rng.uniform(-0.8, 0.8) for _ in range(3)])
        points.append(tuple(frame @ q))
    mesh = bpy.data.meshes.new("points")
    mesh.from_pydata(points, [], [])
    mesh.update()
    target = bpy.data.objects.new("points", mesh)
    bpy.context.scene.collection.objects.link(target)
    lattice = bpy.data.lattices.new("lattice")
    holder = bpy.data.objects.new("lattice", lattice)
    bpy.context.scene.collection.objects.link(holder)
    holder.location = location
    holder.rotation_mode = "QUATERNION"
    holder.rotation_quaternion = rot
    holder.scale = scale
    modifier = target.modifiers.new("Lattice", "LATTICE")
    modifier.object = holder
    modifier.strength = strength
    # Only now that an object uses the lattice: the points then span -0.5..0.5.
    lattice.points_u, lattice.points_v, lattice.points_w = dims
    lattice.interpolation_type_u = TYPES[bases[0]]
    lattice.interpolation_type_v = TYPES[bases[1]]
    lattice.interpolation_type_w = TYPES[bases[2]]
    linear = frame.to_3x3()
    moves = []
    for point in lattice.points:
        d = Vector([rng.uniform(-0.25, 0.25) for _ in range(3)])
        point.co_deform = point.co + d
        moves.append(list(linear @ d))
    lattice.use_outside = use_outside
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = target.evaluated_get(depsgraph).to_mesh()
    deformed = [list(v.co) for v in evaluated.vertices]
    # crusher's frame: world = rotation * frame; the box is min..max in that frame.
    centre = rot.inverted() @ Vector(location)
    half = Vector(scale) * 0.5
    crusher = {
        "dims": list(dims),
        "box": {
            "min": list(centre - half),
            "max": list(centre + half),
            "rotate": [rot.x, rot.y, rot.z, rot.w],
        },
        "basis": list(bases),
        "cvs": [{"translate": m} for m in moves],
    }
    if strength != 1.0:
        crusher["strength"] = strength
    if use_outside:
        crusher["outside_rule"] = True
    return {
        "name": name,
        "peer": "Blender %s Lattice modifier" % bpy.app.version_string,
        "lattice": crusher,
        "points": [list(p) for p in points],
        "deformed": deformed,
    }


def main():
    out = sys.argv[sys.argv.index("--") + 1]
    os.makedirs(out, exist_ok=True)
    for case in CASES:
        result = build(case)
        with open(os.path.join(out, result["name"] + ".json"), "w") as f:
            json.dump(result, f, indent=None, separators=(",", ":"))
        print("wrote", result["name"])


main()
