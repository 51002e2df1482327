"""``umbra.ground_penumbra``: the ground-plane shadow of a light with a size, as two
meshes per caster: the umbra (every light sample shadowed: the intersection of the
samples' shadows) and the penumbra (some but not all: their union less the umbra)."""
import bpy

from .common import InputsPollMixin, as_rendered, per_caster
from .ground_shadow import ground_inputs, scene_lift

PENUMBRA_COLLECTION = "Umbra Penumbra"
PENUMBRA_KIND = "ground_penumbra"


def penumbra_inputs(context):
    """``(light, ground, casters, problem)``: the ground-plane method's inputs, and a
    sentence for the user when they are missing or the light has no size."""
    from ..soft_light import light_size
    light, ground, casters, problem = ground_inputs(context)
    if not problem and light_size(light) <= 0:
        problem = "The light has no size: give the sun an angle or the lamp a radius"
    return light, ground, casters, problem


class UMBRA_OT_ground_penumbra(InputsPollMixin, bpy.types.Operator):
    """Build each caster's umbra and penumbra on the ground from samples of the light's
    size (a sun's angle, a lamp's radius)"""

    bl_idname = "umbra.ground_penumbra"
    bl_label = "Umbra and Penumbra"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def problem(context):
        return penumbra_inputs(context)[3]

    @as_rendered
    def execute(self, context):
        import numpy as np

        from .. import mesh_write, scene_read, soft_light
        from ..core.errors import UmbraError
        from ..core.ground_shadow import PolygonMesh, ground_shadow
        from ..core.polygon2d import convex_hull
        from ..core.soft import umbra_and_penumbra
        light_obj, ground, casters, problem = penumbra_inputs(context)
        if problem:
            self.report({'ERROR'}, problem)
            return {'CANCELLED'}
        settings = context.scene.umbra
        depsgraph = context.evaluated_depsgraph_get()
        samples = soft_light.sample_lights(context.scene, depsgraph, light_obj, max(2, settings.soft_samples))
        plane, ground_points = scene_read.ground_plane(ground, depsgraph)
        hull = convex_hull(plane.to_2d(ground_points)) if settings.clip_to_ground else None

        def compute(caster):
            vertices, faces, face_edges = scene_read.world_mesh(caster, depsgraph)
            layers = []
            for sample in samples:
                mesh = ground_shadow(vertices, faces, plane, sample, face_edges=face_edges, lift=0.0,
                                     horizon_limit_deg=np.degrees(settings.horizon_limit), ground_hull=hull).mesh
                # One projection for all the faces, then split: a mesh's shadow has hundreds.
                corners = plane.to_2d(mesh.vertices[mesh.corners]) if len(mesh.corners) else np.zeros((0, 2))
                layers.append(np.split(corners, np.cumsum(mesh.sizes)[:-1]) if len(mesh.sizes) else [])
            return umbra_and_penumbra(layers)

        try:
            results = per_caster(context, casters, compute)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
        collection = mesh_write.output_collection(context.scene, PENUMBRA_COLLECTION)
        mesh_write.remove_outputs(collection, PENUMBRA_KIND, {c.name for c in casters})
        dark = tuple(settings.shadow_color)
        materials = {"Umbra": mesh_write.dark_material("Umbra Umbra", dark),
                     "Penumbra": mesh_write.dark_material("Umbra Penumbra", tuple(0.5 * (1.0 + c) for c in dark[:3])
                                                          + tuple(dark[3:]))}
        counts = []
        base_lift = scene_lift(context.scene, depsgraph, settings.shadow_offset)
        for caster, (umbra, penumbra) in results:
            for part, pieces in (("Umbra", umbra), ("Penumbra", penumbra)):
                if not pieces:
                    continue
                # The penumbra a little above the ground, the umbra a little above that.
                lift = base_lift * (2.0 if part == "Umbra" else 1.0)
                points = np.concatenate([plane.from_2d(p, lift) for p in pieces])
                sizes = np.array([len(p) for p in pieces], dtype=np.int64)
                data = mesh_write.polygon_mesh(f"{caster.name} {part}",
                                               PolygonMesh(points, np.arange(len(points)), sizes))
                mesh_write.link_output(collection, f"{caster.name} {part}", data, PENUMBRA_KIND, caster.name,
                                       materials[part])
            counts.append(f"{caster.name}: {len(umbra)} umbra and {len(penumbra)} penumbra pieces")
        self.report({'INFO'}, f"{PENUMBRA_COLLECTION} from {len(samples)} light samples: " + "; ".join(counts))
        return {'FINISHED'}
