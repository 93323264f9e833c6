"""Blender add-on: File > Import > Tree from photo / Tree from scan (treerecon, issue #18).

Calls the treerecon Python module (bindings/python; it must be importable by Blender's Python,
e.g. Debian's blender with PYTHONPATH=PREFIX/lib/python3/dist-packages) and builds a Blender
mesh with a bark and a leaves material.
"""
bl_info = {
    "name": "treerecon: trees from photos and scans",
    "author": "treerecon",
    "version": (0, 1, 0),
    "blender": (3, 0, 0),
    "location": "File > Import > Tree from photo / Tree from scan",
    "description": "A grown tree from one photo or mask, or a fitted tree from a point cloud",
    "category": "Import-Export",
}

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

SPECIES = [(s, s.capitalize(), "") for s in ("oak", "maple", "birch", "pine", "willow", "apple", "acacia")]
SEASONS = [(s, s.capitalize(), "") for s in ("spring", "summer", "autumn", "winter")]
LODS = [("0", "Full", "Every triangle"), ("1", "Medium", "About 40 % of the bark triangles"),
        ("2", "Low", "About 15 % of the bark triangles")]
# Base colours of the two materials (linear RGB): grey-brown bark, mid green leaves.
BARK_COLOUR = (0.18, 0.12, 0.08, 1.0)
LEAF_COLOUR = (0.10, 0.30, 0.06, 1.0)


def _material(name, colour):
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = colour
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = colour
    return mat


def build_object(context, tree, name, lod=0, y_up=True):
    """A Blender object from a treerecon.Tree (level of detail `lod`); the leaf cards' faces get
    the leaves material, every other face the bark."""
    vertices, faces = tree.lod(min(lod, tree.lod_count - 1))
    verts = vertices.tolist()
    if y_up:  # treerecon's grown trees are Y up; Blender is Z up
        verts = [(x, -z, y) for x, y, z in verts]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces.tolist())
    mesh.update()
    mesh.materials.append(_material("treerecon bark", BARK_COLOUR))
    mesh.materials.append(_material("treerecon leaves", LEAF_COLOUR))
    index = [0] * len(faces)
    for material, first, count in tree.parts(min(lod, tree.lod_count - 1)):
        if "leaves" in material:
            index[first:first + count] = [1] * count
    mesh.polygons.foreach_set("material_index", index)
    obj = bpy.data.objects.new(name, mesh)
    context.collection.objects.link(obj)
    return obj


class ImportTreeFromPhoto(bpy.types.Operator, ImportHelper):
    """Grow a tree from one photo or a black-and-white mask"""
    bl_idname = "import_scene.treerecon_photo"
    bl_label = "Tree from photo"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: StringProperty(default="*.jpg;*.jpeg;*.png", options={"HIDDEN"})
    species: EnumProperty(name="Species", items=SPECIES, default="oak")
    season: EnumProperty(name="Season", items=SEASONS, default="summer")
    seed: IntProperty(name="Seed", default=1, min=0)
    height: FloatProperty(name="Height (m)", default=10.0, min=0.1, max=200.0)
    lod: EnumProperty(name="Level of detail", items=LODS, default="0")

    def execute(self, context):
        import treerecon
        try:
            tree = treerecon.tree_from_photo(self.filepath, species=self.species, season=self.season,
                                             seed=self.seed, height=self.height, lod=self.lod != "0")
        except (ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        build_object(context, tree, "Tree", lod=int(self.lod), y_up=True)
        for w in tree.warnings:
            self.report({"WARNING"}, w)
        return {"FINISHED"}


class ImportTreeFromScan(bpy.types.Operator, ImportHelper):
    """Reconstruct a tree from a point cloud of one tree (PLY, XYZ, LAS, LAZ)"""
    bl_idname = "import_scene.treerecon_scan"
    bl_label = "Tree from scan"
    bl_options = {"REGISTER", "UNDO"}
    filter_glob: StringProperty(default="*.ply;*.xyz;*.txt;*.las;*.laz", options={"HIDDEN"})
    season: EnumProperty(name="Season", items=SEASONS, default="summer")
    seed: IntProperty(name="Seed", default=1, min=0)
    leaves: BoolProperty(name="Leaf cards", default=True)

    def execute(self, context):
        import treerecon
        try:
            points = treerecon.read_point_cloud(self.filepath)
            tree = treerecon.tree_from_cloud(points, season=self.season, seed=self.seed, leaves=self.leaves)
        except (ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        build_object(context, tree, "Tree scan", lod=0, y_up=False)
        for w in tree.warnings:
            self.report({"WARNING"}, w)
        return {"FINISHED"}


def _menu(self, context):
    self.layout.operator(ImportTreeFromPhoto.bl_idname, text="Tree from photo (.jpg, .png)")
    self.layout.operator(ImportTreeFromScan.bl_idname, text="Tree from scan (.ply, .las, .xyz)")


CLASSES = (ImportTreeFromPhoto, ImportTreeFromScan)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.TOPBAR_MT_file_import.append(_menu)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(_menu)
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
