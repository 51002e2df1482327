"""``umbra.export_gltf``: File > Export > Umbra Baked Shadows (.glb): the scene as a render
shows it, Umbra's baked shadows included, for any glTF viewer.

Blender's own glTF export with its default options is right too after a polygon
database (its hidden sources are in the exporter's ``glTF_not_exported`` collection).
This one also leaves out whatever else is hidden from renders (shadow volumes, objects
the user turned off) and carries the scene camera, which the viewer page opens from."""
import bpy
from bpy_extras.io_utils import ExportHelper


def ensure_gltf_exporter():
    """Blender's glTF add-on enabled (headless bpy starts without it)."""
    if not hasattr(bpy.ops.export_scene, "gltf"):
        import addon_utils
        addon_utils.enable("io_scene_gltf2", default_set=True)


class UMBRA_OT_export_gltf(bpy.types.Operator, ExportHelper):
    """Export the scene as a render shows it, with Umbra's baked shadows, to a binary glTF"""

    bl_idname = "umbra.export_gltf"
    bl_label = "Export Umbra Baked Shadows"
    bl_options = {'PRESET'}

    filename_ext = ".glb"
    filter_glob: bpy.props.StringProperty(default="*.glb", options={'HIDDEN'})

    def execute(self, context):
        ensure_gltf_exporter()
        try:
            bpy.ops.export_scene.gltf(filepath=self.filepath, export_format='GLB', use_renderable=True,
                                      export_cameras=True, use_active_scene=True)
        except RuntimeError as err:
            self.report({'ERROR'}, f"The glTF export failed: {err}")
            return {'CANCELLED'}
        self.report({'INFO'}, f"Wrote {self.filepath}")
        return {'FINISHED'}


def menu_entry(self, context):
    self.layout.operator(UMBRA_OT_export_gltf.bl_idname, text="Umbra Baked Shadows (.glb)")
