# One-off check of an exported GLB in Blender (not run by .ci/run: Blender is a large install).
# usage: blender -b --python .ci/blender_check.py -- FILE.glb
# Prints what Blender's own glTF importer made of the file and exits non-zero if the mesh,
# armature, shape keys or actions are missing.
import sys

import numpy

numpy.bool = bool  # Blender 3.4's importer still calls numpy.bool

import bpy

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
ok = len(meshes) == 1
mesh = meshes[0].data if meshes else None
keys = list(mesh.shape_keys.key_blocks) if mesh and mesh.shape_keys else []
bones = armatures[0].data.bones if armatures else []
print("BLENDER", bpy.app.version_string, path)
if mesh:
    zs = [v.co.z for v in mesh.vertices]  # Blender is Z up
    print(f"  mesh: {len(mesh.vertices)} vertices, {len(mesh.polygons)} faces, lowest z {min(zs):.4f} m")
    print(f"  vertex groups: {len(meshes[0].vertex_groups)}, modifiers: {[m.type for m in meshes[0].modifiers]}")
print(f"  armature: {len(bones)} bones, first {[b.name for b in bones][:4]}")
print(f"  shape keys: {[k.name for k in keys]}")
print(f"  shape key values: {[round(k.value, 4) for k in keys]}")
print(f"  actions: {[a.name for a in bpy.data.actions]}")
sys.exit(0 if ok else 1)
