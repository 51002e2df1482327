"""``umbra.shadow_volume``: one closed shadow-volume mesh per caster."""
import bpy

from .common import NO_LIGHT, InputsPollMixin, as_rendered, per_caster

VOLUME_COLLECTION = "Umbra Volumes"
VOLUME_KIND = "shadow_volume"


def volume_inputs(context):
    """``(light, casters, problem)``: the light and the meshes that get volumes."""
    from .. import scene_read
    scene = context.scene
    light = scene_read.chosen_light(scene)
    if light is None:
        return None, [], NO_LIGHT
    selected = [o for o in getattr(context, "selected_objects", []) or []
                if o.type in scene_read.GEOMETRY_TYPES and not scene_read.is_umbra_output(o)]
    # Every rendered mesh can hide the light from another, receivers included.
    casters = selected or scene_read.shadow_meshes(scene, context.view_layer)
    if not casters:
        return light, [], "No mesh to cast shadows: add or select meshes"
    return light, casters, ""


class UMBRA_OT_shadow_volume(InputsPollMixin, bpy.types.Operator):
    """Build the shadow volume of each caster: silhouette sides, near and far caps"""

    bl_idname = "umbra.shadow_volume"
    bl_label = "Shadow Volumes"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def problem(context):
        return volume_inputs(context)[2]

    @as_rendered
    def execute(self, context):
        import numpy as np

        from .. import mesh_write, scene_read
        from ..core.errors import UmbraError
        from ..core.shadow_volume import box_normals, far_plane, scene_reach, shadow_volume, shadows_nothing

        settings = context.scene.umbra
        light_obj, casters, problem = volume_inputs(context)
        if problem:
            self.report({'ERROR'}, problem)
            return {'CANCELLED'}
        depsgraph = context.evaluated_depsgraph_get()
        try:
            light = scene_read.light_of(light_obj, depsgraph)
            boxes = scene_read.scene_boxes(context.scene, depsgraph)
            scene_points = np.concatenate(list(boxes.values())) if boxes else np.zeros((0, 3))
            # A flat object's plane (a tilted ground) is a good place for volumes to stop.
            normals = box_normals(np.array(list(boxes.values())))

            def compute(caster):
                vertices, faces, face_edges = scene_read.world_mesh(caster, depsgraph)
                others = [b for name, b in boxes.items() if name != caster.name]
                if shadows_nothing(vertices, light, np.concatenate(others) if others else np.zeros((0, 3)),
                                   box=boxes.get(caster.name)):
                    # Model no more than the scene needs: a flat receiver with everything
                    # on its lit side would get a volume that holds nothing.
                    return None
                reach = scene_reach(light, scene_points, vertices)
                far = None if settings.volume_infinite else far_plane(light, scene_points, vertices, normals, reach)
                return shadow_volume(vertices, faces, light, reach=reach, infinite=settings.volume_infinite,
                                     face_edges=face_edges, far=far), reach

            results = per_caster(context, casters, compute)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}

        collection = mesh_write.output_collection(context.scene, VOLUME_COLLECTION)
        mesh_write.remove_outputs(collection, VOLUME_KIND, {c.name for c in casters})
        paths = []
        for caster, result in results:
            volume, reach = result if result is not None else (None, None)
            if volume is None:
                paths.append(f"{caster.name}: flat, nothing behind it, no volume needed")
                continue
            if volume.empty:
                paths.append(f"{caster.name}: no face sees the light")
                continue
            obj = write_volume(collection, caster.name, volume, reach)
            obj.display_type = 'WIRE'
            obj.hide_render = True
            # A volume is a tool, not a surface: a default glTF export must not carry it
            # as a solid that hides the scene.
            mesh_write.not_exported_collection().objects.link(obj)
            paths.append(f"{caster.name}: {volume.path} ({volume.silhouette_edges} silhouette edges, "
                         f"{len(volume.faces)} faces)")
        self.report({'INFO'}, f"Shadow volumes of {len(casters)} mesh(es) from '{light_obj.name}'"
                              f"{' to infinity' if settings.volume_infinite else ''}: " + "; ".join(paths))
        return {'FINISHED'}


def write_volume(collection, source, volume, reach):
    """A mesh object for ``volume``: displayable positions, plus (for a volume with points
    at infinity) the homogeneous coordinates as the attributes ``umbra_xyz``/``umbra_w``."""
    from .. import mesh_write
    from ..core.ground_shadow import PolygonMesh
    import numpy as np
    mesh = PolygonMesh(volume.finite_vertices(reach), volume.faces.reshape(-1),
                       np.full(len(volume.faces), 3, dtype=np.int64))
    data = mesh_write.polygon_mesh(f"{source} Volume", mesh, validate=False)
    if np.any(volume.vertices[:, 3] != 1.0):
        # Only points at infinity need more than the positions themselves.
        mesh_write.point_attribute(data, "umbra_xyz", 'FLOAT_VECTOR', volume.vertices[:, :3])
        mesh_write.point_attribute(data, "umbra_w", 'FLOAT', volume.vertices[:, 3])
    data["umbra_n_cap"] = int(volume.n_cap)
    data["umbra_path"] = volume.path
    if volume.far_plane is not None:
        data["umbra_far_plane"] = [*map(float, volume.far_plane.normal), float(volume.far_plane.offset)]
    return mesh_write.link_output(collection, f"{source} Volume", data, VOLUME_KIND, source)
