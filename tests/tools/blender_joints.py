"""Run by a Python that has Blender's ``bpy`` (tests/test_free_root.py): import a BVH or glTF file with
Blender's own importer and write every bone's head in world space at the given frames, as JSON.

    python blender_joints.py FILE OUT.json FRAME[,FRAME...] [ANIMATION]
"""

import json
import sys

import bpy

path, out, frames = sys.argv[1], sys.argv[2], [int(f) for f in sys.argv[3].split(",")]
bpy.ops.wm.read_factory_settings(use_empty=True)
if path.lower().endswith(".bvh"):
    bpy.ops.import_anim.bvh(filepath=path, global_scale=1.0, frame_start=1, use_fps_scale=False)
else:
    bpy.ops.import_scene.gltf(filepath=path)
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
if len(sys.argv) > 4:
    arm.animation_data.action = next(a for a in bpy.data.actions if a.name.startswith(sys.argv[4]))
heads = {}
for f in frames:
    bpy.context.scene.frame_set(f)
    bpy.context.view_layer.update()
    heads[f] = {b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}
with open(out, "w") as stream:
    json.dump(heads, stream)
