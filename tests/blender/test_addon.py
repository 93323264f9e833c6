"""Headless test of the Blender add-on (bindings/blender): blender --background --factory-startup
--python-exit-code 1 --python tests/blender/test_addon.py -- SOURCE_DIR [RENDER.png]
Imports a tree from the bundled mask and one from the bundled scan through the File > Import
operators, checks the objects, and renders the first to RENDER.png when given."""
import os
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
source = argv[0]
render_path = argv[1] if len(argv) > 1 else None
sys.path.insert(0, os.path.join(source, "bindings", "blender"))
import treerecon_import  # noqa: E402

treerecon_import.register()
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)

r = bpy.ops.import_scene.treerecon_photo(filepath=os.path.join(source, "examples", "tree_mask.png"),
                                         species="oak", season="autumn", seed=2, height=8.0, lod="1")
assert r == {"FINISHED"}, r
tree = bpy.data.objects["Tree"]
assert len(tree.data.polygons) > 100, len(tree.data.polygons)
names = [m.name for m in tree.data.materials]
assert names == ["treerecon bark", "treerecon leaves"], names
used = {p.material_index for p in tree.data.polygons}
assert used == {0, 1}, used  # bark and autumn leaves
zs = [v.co.z for v in tree.data.vertices]
assert 6.0 < max(zs) - min(zs) < 10.0, (min(zs), max(zs))  # 8 m tall, Z up in Blender

r = bpy.ops.import_scene.treerecon_scan(filepath=os.path.join(source, "examples", "scan_small.xyz"), seed=1)
assert r == {"FINISHED"}, r
assert len(bpy.data.objects["Tree scan"].data.polygons) > 100

try:  # the operator reports the error (an exception in background mode) and cancels
    r = bpy.ops.import_scene.treerecon_photo(filepath=os.path.join(source, "examples", "missing.png"))
    assert r == {"CANCELLED"}, r
except RuntimeError as e:
    assert "no such file" in str(e), e

if render_path:
    bpy.data.objects.remove(bpy.data.objects["Tree scan"])
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -22.0, 4.5)
    cam.rotation_euler = (1.5, 0.0, 0.0)
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.8, 0.2, 0.5)
    scene.collection.objects.link(sun)
    scene.world = scene.world or bpy.data.worlds.new("World")
    scene.world.color = (0.6, 0.7, 0.85)
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.color_type = "MATERIAL"
    scene.display.shading.light = "STUDIO"
    scene.render.resolution_x, scene.render.resolution_y = 480, 480
    scene.render.filepath = render_path
    bpy.ops.render.render(write_still=True)
    assert os.path.exists(render_path)
print("blender add-on test passed")
