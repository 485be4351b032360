# One-off check of an exported GLB in Blender (not run by .ci/run: Blender is a large install).
# usage: blender -b --python .ci/blender_check.py -- FILE.glb [MESHES [CLIPS]]
# Prints what Blender's own glTF importer made of the file and exits non-zero unless it made
# MESHES meshes (default 1: the body; a dressed export has one more per item), each with the
# body's shape keys and on the one armature (an Armature modifier and its vertex groups), and
# an action for each clip of CLIPS (comma-separated, when given; Blender names them
# CLIP_OBJECT, one per animated object), each with curves.
import sys

import numpy

numpy.bool = bool  # Blender 3.4's importer still calls numpy.bool

import bpy

args = sys.argv[sys.argv.index("--") + 1 :]
path = args[0]
expected = int(args[1]) if len(args) > 1 else 1
clips = args[2].split(",") if len(args) > 2 else None
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
bones = armatures[0].data.bones if armatures else []
print("BLENDER", bpy.app.version_string, path)
print(f"  armature: {len(bones)} bones, first {[b.name for b in bones][:4]}")
ok = len(meshes) == expected and len(armatures) == 1
keys_of_body = None
for o in sorted(meshes, key=lambda o: o.name):
    mesh = o.data
    keys = list(mesh.shape_keys.key_blocks) if mesh.shape_keys else []
    zs = [v.co.z for v in mesh.vertices]  # Blender is Z up
    on = [m.object.name for m in o.modifiers if m.type == "ARMATURE" and m.object]
    print(f"  mesh {o.name!r}: {len(mesh.vertices)} vertices, {len(mesh.polygons)} faces, "
          f"lowest z {min(zs):.4f} m, vertex groups {len(o.vertex_groups)}, armature {on}, "
          f"parent {o.parent.name if o.parent else None}")
    print(f"    shape keys: {[k.name for k in keys]}")
    print(f"    shape key values: {[round(k.value, 4) for k in keys]}")
    names = [k.name for k in keys]
    keys_of_body = names if keys_of_body is None else keys_of_body
    ok = ok and len(on) == 1 and len(o.vertex_groups) > 0 and names == keys_of_body
actions = [a.name for a in bpy.data.actions]
print(f"  actions: {actions}")
if clips is not None:
    for clip in clips:
        named = [a for a in actions if a.startswith(clip)]
        ok = ok and bool(named) and all(len(bpy.data.actions[a].fcurves) > 0 for a in named)
print("OK" if ok else "FAILED")
sys.exit(0 if ok else 1)
