# Imports a .glb in headless Blender and prints what arrived: objects (with parents, triangle
# counts, world-space bounds), materials and images. Usage:
#   blender -b --factory-startup --python scripts/blender-import-glb.py -- FILE.glb
import sys

import numpy
if not hasattr(numpy, "bool"):
    numpy.bool = bool  # Debian 12: Blender 3.4's glTF add-on uses np.bool, removed in numpy 1.24

import bpy

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
print("objects", len(bpy.data.objects))
for o in sorted(bpy.data.objects, key=lambda o: o.name):
    line = f"object {o.name} type={o.type} parent={o.parent.name if o.parent else None}"
    if o.type == "MESH":
        world = [o.matrix_world @ v.co for v in o.data.vertices]
        lo = [round(min(p[k] for p in world), 3) for k in range(3)]
        hi = [round(max(p[k] for p in world), 3) for k in range(3)]
        tris = sum(len(p.vertices) - 2 for p in o.data.polygons)
        line += f" triangles={tris} world_min={lo} world_max={hi} materials={[m.name for m in o.data.materials]}"
    print(line)
for m in bpy.data.materials:
    print(f"material {m.name} blend={m.blend_method}")
for img in bpy.data.images:
    print(f"image {img.name} size={tuple(img.size)}")
