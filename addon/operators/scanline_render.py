"""``umbra.scanline_render``: the scan-line renderer's shaded image, with its shadows."""
import bpy

from .common import NO_LIGHT, InputsPollMixin, as_rendered, camera_problem

SCANLINE_IMAGE = "Umbra Scanline"


class UMBRA_OT_scanline_render(InputsPollMixin, bpy.types.Operator):
    """Render the scene row by row with scan-line shadows into the image "Umbra Scanline" """

    bl_idname = "umbra.scanline_render"
    bl_label = "Scan-Line Render"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def problem(context):
        from .. import scene_read
        problem = camera_problem(context.scene)
        if not problem and scene_read.chosen_light(context.scene) is None:
            problem = NO_LIGHT
        if not problem and not scene_read.render_meshes(context.scene, context.view_layer):
            problem = "The scene has no mesh to render: add one (and a ground to catch its shadow)"
        return problem

    @as_rendered
    def execute(self, context):
        from .. import masks, mesh_write
        from ..core.errors import UmbraError
        wm = context.window_manager
        wm.progress_begin(0, 2)
        try:
            depsgraph = context.evaluated_depsgraph_get()
            prepared = masks.scanline_preprocess(context.scene, depsgraph)
            wm.progress_update(1)
            shadow, info, shaded = masks.scanline_mask(context.scene, depsgraph, prepared)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
        finally:
            wm.progress_end()
        mesh_write.grey_image(SCANLINE_IMAGE, shaded)
        n, seen = info["polygons"], info["polygons_seen"]
        self.report({'INFO'}, f"{SCANLINE_IMAGE}: {int(shadow.sum())} shadowed pixels; {info['pairs']} shadow "
                              f"pairs for the {seen} polygons seen, of {n} ({info['pairs'] / max(seen * n, 1):.2%} "
                              "of all pairs they could have)")
        return {'FINISHED'}
