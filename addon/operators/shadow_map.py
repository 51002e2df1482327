"""``umbra.shadow_map``: pass 1, the scene's depth from the light, as an image."""
import bpy

from .common import NO_LIGHT, InputsPollMixin, as_rendered


def map_inputs(context):
    """``(light, problem)`` for the shadow-map method."""
    from .. import scene_read
    scene = context.scene
    light = scene_read.chosen_light(scene)
    if light is None:
        return None, NO_LIGHT
    if not scene_read.render_meshes(scene, context.view_layer):
        return light, "No mesh for the light to see: add meshes"
    return light, ""


class UMBRA_OT_shadow_map(InputsPollMixin, bpy.types.Operator):
    """Render the scene's depth from the light (pass 1 of the shadow map) into an image"""

    bl_idname = "umbra.shadow_map"
    bl_label = "Shadow Map"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def problem(context):
        return map_inputs(context)[1]

    @as_rendered
    def execute(self, context):
        from .. import map_image, masks
        from ..core.errors import UmbraError

        light_obj, problem = map_inputs(context)
        if problem:
            self.report({'ERROR'}, problem)
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, 1)
        try:
            _, shadow_map = masks.shadow_map_pass1(context.scene, context.evaluated_depsgraph_get())
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
        finally:
            wm.progress_end()
        image = map_image.write_map_image(map_image.image_name(light_obj.name), shadow_map)
        views = shadow_map.views
        kind = "orthographic" if views[0].ortho else ("cube map" if len(views) == 6 else "perspective")
        how = f"; resolution {shadow_map.note}" if shadow_map.note else ""
        self.report({'INFO'}, f"'{image.name}': {kind}, {len(views)} x {views[0].resolution}^2 texels{how}")
        return {'FINISHED'}
