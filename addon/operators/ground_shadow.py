"""``umbra.ground_shadow``: shadow meshes on a plane through the projection matrix."""
import bpy

from .common import NO_LIGHT, InputsPollMixin, as_rendered, per_caster, progress_line

SHADOW_COLLECTION = "Umbra Shadows"
SHADOW_KIND = "ground_shadow"


def ground_inputs(context):
    """``(light, ground, casters, problem)`` for the ground-shadow method.

    ``problem`` is a sentence for the user when something is missing, else "".
    Shared by the operator's poll and by the pipeline, which reports it as the reason
    a scene is unsupported.
    """
    from .. import scene_read
    scene = context.scene
    light = scene_read.chosen_light(scene)
    if light is None:
        return None, None, [], NO_LIGHT
    depsgraph = context.evaluated_depsgraph_get()
    ground = scene_read.chosen_ground(scene, depsgraph)
    if ground is None:
        return light, None, [], "No ground: pick a flat mesh as Ground in the Umbra panel"
    casters = scene_read.chosen_casters(context, ground)
    if not casters:
        return light, ground, [], "No caster: select meshes or add meshes besides the ground"
    return light, ground, casters, ""


def scene_lift(scene, depsgraph, offset):
    """The ground shadows' height above the ground: ``offset``, held to a small share of
    the scene's extent (addon.core.ground_shadow.shadow_lift)."""
    import numpy as np

    from .. import scene_read
    from ..core.ground_shadow import shadow_lift
    boxes = list(scene_read.scene_boxes(scene, depsgraph).values())
    return shadow_lift(offset, np.concatenate(boxes) if boxes else np.zeros((0, 3)))


class UMBRA_OT_ground_shadow(InputsPollMixin, bpy.types.Operator):
    """Project the casters onto the ground through the homogeneous shadow matrix"""

    bl_idname = "umbra.ground_shadow"
    bl_label = "Ground Shadows"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def problem(context):
        return ground_inputs(context)[3]

    @as_rendered
    def execute(self, context):
        import time

        import numpy as np

        from .. import mesh_write, scene_read
        from ..core.errors import UmbraError
        from ..core.ground_shadow import ground_shadow
        from ..core.polygon2d import convex_hull

        settings = context.scene.umbra
        light_obj, ground, casters, problem = ground_inputs(context)
        if problem:
            self.report({'ERROR'}, problem)
            return {'CANCELLED'}
        depsgraph = context.evaluated_depsgraph_get()
        try:
            light = scene_read.light_of(light_obj, depsgraph)
            plane, ground_points = scene_read.ground_plane(ground, depsgraph)
            hull = convex_hull(plane.to_2d(ground_points)) if settings.clip_to_ground else None
            lift = scene_lift(context.scene, depsgraph, settings.shadow_offset)

            def compute(caster):
                vertices, faces, face_edges = scene_read.world_mesh(caster, depsgraph)
                return ground_shadow(vertices, faces, plane, light, face_edges=face_edges, lift=lift,
                                     horizon_limit_deg=np.degrees(settings.horizon_limit), ground_hull=hull)

            results = per_caster(context, casters, compute)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}

        started = time.perf_counter()
        collection = mesh_write.output_collection(context.scene, SHADOW_COLLECTION)
        mesh_write.remove_outputs(collection, SHADOW_KIND, {c.name for c in casters})
        material = mesh_write.dark_material("Umbra Shadow", tuple(settings.shadow_color))
        n_shadow = n_caster = 0
        modes = set()
        for caster, shadow in results:
            n_caster += len(caster.data.polygons) if caster.type == 'MESH' else shadow.caster_faces
            if shadow.mode == "empty":
                continue
            data = mesh_write.polygon_mesh(f"{caster.name} Shadow", shadow.mesh)
            mesh_write.link_output(collection, f"{caster.name} Shadow", data, SHADOW_KIND,
                                   caster.name, material)
            n_shadow += shadow.mesh.n_faces
            modes.add(shadow.mode if shadow.mode == "outline" else f"faces ({shadow.reason})")
        if time.perf_counter() - started > 1.0:
            progress_line(f"ground shadows: {len(results)} shadow mesh(es) written", time.perf_counter() - started)
        how = "; ".join(sorted(modes)) or "no shadow falls on the ground"
        capped = f"; offset held to {lift:.3g} for a scene this small" if lift < settings.shadow_offset else ""
        self.report({'INFO'}, f"Ground shadows of {len(casters)} caster(s) on '{ground.name}': "
                              f"{n_shadow} shadow polygon(s) for {n_caster} caster polygon(s); {how}{capped}")
        return {'FINISHED'}
