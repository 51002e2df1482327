"""``umbra.render_mask``: a method's shadow mask from the scene camera, as an image."""
import bpy

from .common import InputsPollMixin, camera_problem

METHODS = [
    ('GROUND_PLANE', "Ground Plane", "Shadow meshes projected onto the ground"),
    ('SHADOW_VOLUME', "Shadow Volume", "Shadow volumes and the +1/-1 count"),
    ('SHADOW_MAP', "Shadow Map", "Two-pass z-buffer shadow map"),
    ('SCANLINE', "Scan-Line", "Scan-line shadows from the light-centred preprocessing"),
    ('POLYGON_DB', "Polygon Database", "Lit and shadowed fragments, rasterized from the camera"),
    ('AUTO', "Auto", "The cheapest method that is exact for this scene (the reason goes to the info line)"),
]
_BUILD = {'GROUND_PLANE': "ground_shadow", 'SHADOW_VOLUME': "shadow_volume", 'SHADOW_MAP': "shadow_map",
          'SCANLINE': "scanline_render", 'POLYGON_DB': "polygon_db"}
MASK_IMAGE = "Umbra Mask"


class UMBRA_OT_render_mask(InputsPollMixin, bpy.types.Operator):
    """Compute the chosen method's shadow mask from the scene camera into the image "Umbra Mask" """

    bl_idname = "umbra.render_mask"
    bl_label = "Render Mask"
    bl_options = {'REGISTER', 'UNDO'}

    method: bpy.props.EnumProperty(name="Method", items=METHODS, default='SHADOW_VOLUME')

    @staticmethod
    def problem(context):
        return camera_problem(context.scene)

    def execute(self, context):
        method, why, resolution = self.method, "", None
        if method == 'AUTO':
            method, why, resolution = choose(context)
            if method is None:
                self.report({'ERROR'}, why)
                return {'CANCELLED'}
        settings = context.scene.umbra
        kept = settings.map_resolution
        if resolution:
            settings.map_resolution = resolution  # for this mask only; put back below
        try:
            return self._mask(context, method, why)
        finally:
            settings.map_resolution = kept

    def _mask(self, context, method, why):
        from .. import masks, scene_read
        wm = context.window_manager
        wm.progress_begin(0, 3)
        try:
            # The mask is of the method's own outputs: build them first, as the button would.
            build = getattr(bpy.ops.umbra, _BUILD[method])
            try:
                build()
            except RuntimeError as err:
                self.report({'ERROR'}, str(err).removeprefix("Error: ").strip())
                return {'CANCELLED'}
            wm.progress_update(1)
            depsgraph = context.evaluated_depsgraph_get()
            size = scene_read.render_size(context.scene)
            if method == 'GROUND_PLANE':
                shadow, info = masks.ground_plane_mask(context.scene, depsgraph, size)
            elif method == 'POLYGON_DB':
                shadow, info = masks.polygon_db_mask(context.scene, depsgraph, size)
            elif method == 'SCANLINE':
                prepared = masks.scanline_preprocess(context.scene, depsgraph)
                shadow, info, _ = masks.scanline_mask(context.scene, depsgraph, prepared, size)
            elif method == 'SHADOW_MAP':
                light, shadow_map = masks.shadow_map_pass1(context.scene, depsgraph)
                shadow, info = masks.shadow_map_mask(context.scene, depsgraph, light, shadow_map, size)
            else:
                shadow, info = masks.shadow_volume_mask(context.scene, depsgraph, size,
                                                        context.scene.umbra.volume_count.lower())
            wm.progress_update(2)
            write_mask_image(shadow)
        finally:
            wm.progress_end()
        extra = f", {info['count']}" if info.get("count") else ""
        self.report({'INFO'}, f"{MASK_IMAGE}: {int(shadow.sum())} of {shadow.size} pixels in shadow "
                              f"({method.replace('_', ' ').lower()}{extra})" + (f". Auto: {why}" if why else ""))
        return {'FINISHED'}


def choose(context):
    """AUTO's ``(method enum, reason, map resolution or None)`` for the scene, with as
    many views as it has cameras; ``(None, message, None)`` when it has no light."""
    from .. import auto_facts, scene_read
    from ..core.auto import choose_method
    scene = context.scene
    if scene_read.chosen_light(scene) is None:
        return None, "The scene has no light: add a sun, spot or point light", None
    views = max(1, sum(1 for o in scene.objects if o.type == 'CAMERA'))
    choice = choose_method(auto_facts.scene_facts(scene, context.evaluated_depsgraph_get(), views))
    return choice.method.upper(), choice.why, choice.params.get("resolution")


def write_mask_image(shadow):
    """Write ``shadow`` ``(h, w) bool`` (top row first) as the image "Umbra Mask": 1 lit, 0 shadow."""
    import numpy as np

    from ..mesh_write import grey_image
    return grey_image(MASK_IMAGE, np.where(shadow, 0.0, 1.0))
