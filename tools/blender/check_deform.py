"""Checks that Blender poses a `crusher deform --time T --out X.gltf` file as crusher did.

Run by hand (Blender 3.4.1; its glTF importer needs numpy: CRUSHER_NUMPY_PATH=.../site-packages):

    crusher deform --model Figure.gltf --lattice L.json --time 0.5 --out squashed.gltf
    crusher deform --model Figure.gltf --lattice L.json --time 0.5 --out squashed.obj
    blender -b --python tools/blender/check_deform.py -- squashed.gltf squashed.obj 12

It imports the glTF, evaluates every mesh at Blender frame FRAME (time FRAME / fps, 24 by
default, so pick a frame at T) and prints the largest distance from each evaluated vertex to the
nearest vertex of crusher's OBJ (posed and deformed in scene space), in parts of its diagonal.
Between animation keys Blender interpolates rotations component by component where glTF says
slerp, which alone differs by ~3e-4 of the diagonal on RiggedFigure; at key times they agree.
"""
import sys, os, math
sys.path.extend(p for p in os.environ.get("CRUSHER_NUMPY_PATH", "").split(":") if p)
import bpy
args = sys.argv[sys.argv.index("--") + 1:]
gltf, obj_path, frame = args[0], args[1], int(args[2])
expected = []
for line in open(obj_path):
    if line.startswith("v "):
        expected.append(tuple(float(c) for c in line.split()[1:4]))
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=gltf)
scene = bpy.context.scene
scene.frame_set(frame)
dg = bpy.context.evaluated_depsgraph_get()
lo = [min(p[c] for p in expected) for c in range(3)]; hi = [max(p[c] for p in expected) for c in range(3)]
diag = math.dist(lo, hi)
worst = 0.0; n = 0
for o in scene.objects:
    if o.type != 'MESH':
        continue
    ev = o.evaluated_get(dg); m = ev.to_mesh()
    for v in m.vertices:
        w = o.matrix_world @ v.co
        p = (w.x, w.z, -w.y)
        worst = max(worst, min(math.dist(p, q) for q in expected) / diag); n += 1
    ev.to_mesh_clear()
print(f"RESULT {n} vertices at Blender frame {frame} (t = {frame / scene.render.fps:.4f} s): worst {worst:.2e} of the diagonal")
