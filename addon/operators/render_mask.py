"""``umbra.render_mask``: a method's shadow mask from the scene camera, as an image."""
import bpy

from .common import NO_LIGHT, InputsPollMixin, as_rendered, camera_problem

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

    @as_rendered
    def execute(self, context):
        from .. import scene_read
        # The source meshes do not change while a mask is made (the methods never alter
        # them): AUTO's facts, each build and each mask share one read of them.
        with scene_read.reading_once():
            return self._execute(context)

    def _execute(self, context):
        method, why, resolution = self.method, "", None
        if method == 'AUTO':
            method, why, resolution = choose(context)
            if method is None:
                self.report({'ERROR'}, why)
                return {'CANCELLED'}
        from ..overrides import temporarily
        # AUTO's map resolution is for this mask only.
        with temporarily([(context.scene.umbra, "map_resolution", resolution)] if resolution else []):
            return self._mask(context, method, why)

    def _mask(self, context, method, why):
        from .. import scene_read, soft_light
        scene = context.scene
        settings = scene.umbra
        light_obj = scene_read.chosen_light(scene)
        soft = settings.soft_shadows and settings.soft_samples > 1 and light_obj is not None \
            and soft_light.light_size(light_obj) > 0
        samples = soft_light.sample_lights(scene, context.evaluated_depsgraph_get(), light_obj,
                                           settings.soft_samples) if soft else [None]
        wm = context.window_manager
        wm.progress_begin(0, len(samples))
        shadows = []
        try:
            for k, sample in enumerate(samples):
                try:
                    if sample is None:
                        shadow, info = one_mask(context, method)
                    else:
                        with soft_light.posed_as(light_obj, sample):
                            shadow, info = one_mask(context, method)
                except RuntimeError as err:
                    self.report({'ERROR'}, str(err).removeprefix("Error: ").strip())
                    return {'CANCELLED'}
                shadows.append(shadow)
                wm.progress_update(k + 1)
        finally:
            wm.progress_end()
        name = method.replace('_', ' ').lower()
        tail = f". Auto: {why}" if why else ""
        if soft:
            visibility = soft_light.averaged_visibility(scene, context.evaluated_depsgraph_get(), samples, shadows,
                                                        scene_read.render_size(scene))
            write_mask_image(visibility)
            self.report({'INFO'}, f"{MASK_IMAGE}: visibility from {len(samples)} light samples ({name}); "
                                  f"{int((visibility < 1).sum())} of {visibility.size} pixels not fully lit, "
                                  f"{int((visibility == 0).sum())} in umbra{tail}")
            return {'FINISHED'}
        shadow = shadows[0]
        write_mask_image(shadow)
        extra = f", {info['count']}" if info.get("count") else ""
        self.report({'INFO'}, f"{MASK_IMAGE}: {int(shadow.sum())} of {shadow.size} pixels in shadow "
                              f"({name}{extra}){tail}")
        return {'FINISHED'}


def one_mask(context, method):
    """Build ``method``'s outputs (as its button would) and its hard mask from the scene
    camera: ``(shadow (h, w) bool, info)``.  Raises RuntimeError when the build fails."""
    from .. import masks, scene_read
    from ..core.errors import UmbraError
    build = getattr(bpy.ops.umbra, _BUILD[method])
    if not build.poll():
        # The build's own sentence, not Blender's "Operator bpy.ops.umbra.X.poll() ...".
        raise UmbraError(_build_class(method).problem(context) or f"{method.replace('_', ' ').title()} "
                         "cannot run on this scene")
    build()
    scene = context.scene
    depsgraph = context.evaluated_depsgraph_get()
    size = scene_read.render_size(scene)
    if method == 'GROUND_PLANE':
        return masks.ground_plane_mask(scene, depsgraph, size)
    if method == 'POLYGON_DB':
        from ..database_view import polygon_db_mask
        return polygon_db_mask(scene, depsgraph, size)
    if method == 'SCANLINE':
        prepared = masks.scanline_preprocess(scene, depsgraph)
        shadow, info, _ = masks.scanline_mask(scene, depsgraph, prepared, size)
        return shadow, info
    if method == 'SHADOW_MAP':
        light, shadow_map = masks.shadow_map_pass1(scene, depsgraph)
        return masks.shadow_map_mask(scene, depsgraph, light, shadow_map, size)
    return masks.shadow_volume_mask(scene, depsgraph, size, scene.umbra.volume_count.lower())


def _build_class(method):
    """The operator class that builds ``method``'s outputs."""
    from .ground_shadow import UMBRA_OT_ground_shadow
    from .polygon_db import UMBRA_OT_polygon_db
    from .scanline_render import UMBRA_OT_scanline_render
    from .shadow_map import UMBRA_OT_shadow_map
    from .shadow_volume import UMBRA_OT_shadow_volume
    return {'GROUND_PLANE': UMBRA_OT_ground_shadow, 'SHADOW_VOLUME': UMBRA_OT_shadow_volume,
            'SHADOW_MAP': UMBRA_OT_shadow_map, 'SCANLINE': UMBRA_OT_scanline_render,
            'POLYGON_DB': UMBRA_OT_polygon_db}[method]


def choose(context):
    """AUTO's ``(method enum, reason, map resolution or None)`` for the scene, with as
    many views as it has cameras; ``(None, message, None)`` when it has no light."""
    from .. import auto_facts, scene_read
    from ..core.auto import choose_method
    scene = context.scene
    if scene_read.chosen_light(scene) is None:
        return None, NO_LIGHT, None
    views = max(1, sum(1 for o in scene.objects if o.type == 'CAMERA'))
    choice = choose_method(auto_facts.scene_facts(scene, context.evaluated_depsgraph_get(), views))
    return choice.method.upper(), choice.why, choice.params.get("resolution")


def write_mask_image(mask):
    """Write ``mask`` (top row first) as the image "Umbra Mask": a ``(h, w) bool`` shadow
    as 1 lit, 0 shadow; a ``(h, w) float`` visibility as it is."""
    import numpy as np

    from ..mesh_write import grey_image
    mask = np.asarray(mask)
    return grey_image(MASK_IMAGE, np.where(mask, 0.0, 1.0) if mask.dtype == bool else mask)
