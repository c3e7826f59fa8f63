"""Write a Blender lattice object as crusher's lattice JSON (and optionally its mesh as OBJ).

Run inside Blender, for example on a saved file:

    blender scene.blend --background --python tools/blender/export_lattice.py -- \
        --lattice Lattice --out lattice.json [--mesh Suzanne --obj suzanne.obj]

then `crusher deform --model suzanne.obj --lattice lattice.json --out squashed.obj` deforms
the mesh as Blender's Lattice modifier does (to about 1e-7 of the box: Blender works in f32).

What is converted:
- the box: the lattice object's transform (location, rotation, positive scale) applied to the
  span of the points' rest coordinates, so either of Blender's point spacings works (points
  set while the lattice is used by an object span -0.5..0.5; set before, they span n-1
  units);
- the points' moves, co_deform - co, into world space, in Blender's point order
  u + nu*(v + nv*w), which is crusher's CV order;
- the interpolation type of each axis (`basis`), the modifier's strength, and the lattice's
  "Outside" option (`outside_rule`);
- with --mesh, the mesh object's evaluated-free vertices in world space as OBJ (v and f lines),
  taking the modifier's strength from that object's Lattice modifier.
Points per axis must be 2 to 16 (crusher's limit today).
"""

import argparse
import json
import sys

import bpy
from mathutils import Vector

BASES = {
    "KEY_BSPLINE": "bspline",
    "KEY_LINEAR": "linear",
    "KEY_CATMULL_ROM": "catmull-rom",
    "KEY_CARDINAL": "cardinal",
}


def export(lattice_name, out, mesh_name=None, obj_path=None):
    holder = bpy.data.objects[lattice_name]
    lattice = holder.data
    world = holder.matrix_world
    location, rotation, scale = world.decompose()
    if min(scale) <= 0:
        raise SystemExit("the lattice object's scale must be positive on every axis")
    dims = (lattice.points_u, lattice.points_v, lattice.points_w)
    rests = [p.co for p in lattice.points]
    low = Vector([min(c[a] for c in rests) for a in range(3)])
    high = Vector([max(c[a] for c in rests) for a in range(3)])
    # World = rotation * frame; in the frame the box is R^T t + S * (rest span).
    origin = rotation.inverted() @ location
    box_min = origin + Vector([scale[a] * low[a] for a in range(3)])
    box_max = origin + Vector([scale[a] * high[a] for a in range(3)])
    linear = world.to_3x3()
    moves = [list(linear @ (p.co_deform - p.co)) for p in lattice.points]
    crusher = {
        "dims": list(dims),
        "box": {
            "min": list(box_min),
            "max": list(box_max),
            "rotate": [rotation.x, rotation.y, rotation.z, rotation.w],
        },
        "basis": [
            BASES[lattice.interpolation_type_u],
            BASES[lattice.interpolation_type_v],
            BASES[lattice.interpolation_type_w],
        ],
        "cvs": [{"translate": m} for m in moves],
    }
    if lattice.use_outside:
        crusher["outside_rule"] = True
    if mesh_name:
        target = bpy.data.objects[mesh_name]
        modifiers = [m for m in target.modifiers if m.type == "LATTICE" and m.object == holder]
        if modifiers and modifiers[0].strength != 1.0:
            crusher["strength"] = modifiers[0].strength
        if obj_path:
            mesh = target.data
            with open(obj_path, "w") as f:
                for v in mesh.vertices:
                    p = target.matrix_world @ v.co
                    f.write("v %r %r %r\n" % (p.x, p.y, p.z))
                for poly in mesh.polygons:
                    f.write("f " + " ".join(str(i + 1) for i in poly.vertices) + "\n")
    with open(out, "w") as f:
        json.dump(crusher, f, indent=1)
    print("wrote", out)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lattice", required=True, help="the lattice object's name")
    parser.add_argument("--out", required=True, help="the lattice JSON to write")
    parser.add_argument("--mesh", help="the deformed mesh object's name (strength, OBJ)")
    parser.add_argument("--obj", help="write the mesh's rest vertices in world space here")
    args = parser.parse_args(argv)
    export(args.lattice, args.out, args.mesh, args.obj)


main()
