"""``umbra.bake_uv`` and ``umbra.texture_material``: two-part texture mapping baked into a
UV layer, and a material that shows a texture through it."""
import bpy

S_ITEMS = [
    ('PLANE', "Plane", "Project straight down from a plane above the object"),
    ('CYLINDER', "Cylinder", "Wrap the texture round a tube, like a gift"),
    ('SPHERE', "Sphere", "A globe: equirectangular or Mercator"),
    ('BOX', "Box", "Six planar projections, one per face of a box"),
]
O_ITEMS = [
    ('REFLECTION', "Reflection", "The camera's view ray mirrored off the surface: environment mapping"),
    ('NORMAL', "Normal", "Follow the surface normal out to the intermediate surface"),
    ('CENTROID', "Centroid", "The line from the object's centre through the point"),
    ('INTERMEDIATE', "Intermediate", "The intermediate surface's own normal line through the point"),
]
SURFACE_ITEMS = [
    ('ENCLOSING', "Enclosing", "Fitted around the object (times the factor)"),
    ('OBJECT', "Object", "The unit surface in the frame of another object, usually an empty"),
    ('INFINITE', "Infinite", "Directions only, world-aligned: an environment that does not turn with the object"),
]
PROJECTION_ITEMS = [
    ('EQUIRECTANGULAR', "Equirectangular", "Latitude and longitude, as Cycles' sphere projection"),
    ('MERCATOR', "Mercator", "Conformal; the latitude is clamped where it diverges"),
]


def layer_name(s_map, o_map):
    """The UV layer a bake writes: ``Umbra <S> <O>`` with the mappings' names, e.g.
    "Umbra SPHERE REFLECTION"."""
    return f"Umbra {s_map} {o_map}"


def _selected_meshes(context):
    return [o for o in getattr(context, "selected_objects", []) or [] if o.type == 'MESH']


class UMBRA_OT_bake_uv(bpy.types.Operator):
    """Bake a two-part texture mapping (S to the intermediate surface, O to the object) into a UV layer"""

    bl_idname = "umbra.bake_uv"
    bl_label = "Bake UV"
    bl_options = {'REGISTER', 'UNDO'}

    s_map: bpy.props.EnumProperty(name="S Mapping", items=S_ITEMS, default='SPHERE')
    projection: bpy.props.EnumProperty(name="Projection", items=PROJECTION_ITEMS, default='EQUIRECTANGULAR')
    o_map: bpy.props.EnumProperty(name="O Mapping", items=O_ITEMS, default='NORMAL')
    surface: bpy.props.EnumProperty(name="Surface", items=SURFACE_ITEMS, default='ENCLOSING')
    surface_object: bpy.props.StringProperty(name="Surface Object", description="Object whose frame holds the unit surface")
    factor: bpy.props.FloatProperty(name="Factor", default=1.1, min=1.0, soft_max=4.0,
                                    description="How much bigger than the object the enclosing surface is")
    mercator_limit: bpy.props.FloatProperty(name="Mercator Limit", default=85.0, min=1.0, max=89.9,
                                            description="Latitude (degrees) where Mercator is clamped")
    environment_u: bpy.props.BoolProperty(
        name="Environment Texture u", default=False,
        description="Mirror u for images made for Cycles' Environment Texture node (u = 1 - u)")

    @classmethod
    def poll(cls, context):
        if not _selected_meshes(context):
            cls.poll_message_set("Select the meshes to bake a UV layer on")
            return False
        return True

    def execute(self, context):
        import numpy as np

        from ..core.errors import UmbraError
        from ..core.projection import apply_homogeneous
        from ..core.texture_map import Surface, corner_uvs, enclosing_surface, environment_u, o_map
        from ..scene_read import checked_matrix, checked_points, matrix_to_numpy
        eye = None
        if self.o_map == 'REFLECTION':
            if context.scene.camera is None:
                self.report({'ERROR'}, "Reflection mapping bakes for the scene camera, and there is none")
                return {'CANCELLED'}
            eye = matrix_to_numpy(context.scene.camera.matrix_world)[:3, 3]
        surface_obj = None
        if self.surface == 'OBJECT':
            surface_obj = bpy.data.objects.get(self.surface_object)
            if surface_obj is None:
                self.report({'ERROR'}, f"No object named '{self.surface_object}' to hold the surface")
                return {'CANCELLED'}
        name = layer_name(self.s_map, self.o_map)
        total_missed = 0
        try:
            for obj in _selected_meshes(context):
                mesh = obj.data
                need_normals = self.o_map in ('NORMAL', 'REFLECTION') or self.s_map == 'BOX'
                positions, corner_vert, face_start, normals = _corner_arrays(mesh, need_normals)
                # Refused here, as the scene readers refuse them: NaN UVs otherwise.
                matrix = checked_matrix(obj.name, matrix_to_numpy(obj.matrix_world))
                checked_points(obj.name, np.asarray(positions).reshape(-1, 3))
                points = apply_homogeneous(matrix[:3], positions)[corner_vert]
                # Normals take the inverse transpose, so a squashed object keeps them normal.
                world_normals = normals @ np.linalg.inv(matrix[:3, :3]) if need_normals else np.zeros_like(points)
                if self.surface == 'INFINITE':
                    surface = Surface(self.s_map, None, True)
                elif surface_obj is not None:
                    surface = Surface(self.s_map, checked_matrix(surface_obj.name,
                                                                 matrix_to_numpy(surface_obj.matrix_world)))
                else:
                    surface = enclosing_surface(self.s_map, positions, matrix, self.factor)
                centroid = (positions.mean(axis=0) @ matrix[:3, :3].T + matrix[:3, 3]) if len(positions) else np.zeros(3)
                # A box face is picked by the object's own-frame normal, as Cycles does, at
                # the polygon's centre (its corners' mean normal): one face per polygon is
                # one planar projection, which its UVs interpolate exactly, where corners
                # of different faces would smear the texture across the whole polygon.
                box_normals = _polygon_mean(world_normals, face_start) if self.s_map == 'BOX' else None
                q, axis, missed = o_map(self.o_map, surface, points, world_normals, centroid, eye,
                                        normal_frame=matrix, box_normals=box_normals)
                uv = corner_uvs(self.s_map, q, axis, face_start, self.projection, self.mercator_limit)
                if self.environment_u:
                    uv[:, 0] = environment_u(uv[:, 0])
                layer = mesh.uv_layers.get(name) or mesh.uv_layers.new(name=name)
                if layer is None:
                    raise UmbraError(f"'{obj.name}' already has {len(mesh.uv_layers)} UV layers, Blender's "
                                     "limit: remove one to bake another")
                layer.data.foreach_set("uv", uv.astype(np.float32).ravel())
                total_missed += int(missed.sum())
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
        extra = " for the scene camera" if eye is not None else ""
        missed = f"; {total_missed} corner(s) missed the surface and took its nearest point" if total_missed else ""
        self.report({'INFO'}, f"UV layer '{name}'{extra} on {len(_selected_meshes(context))} mesh(es){missed}")
        return {'FINISHED'}


def _polygon_mean(corner_values, face_start):
    """Each corner's polygon's mean of ``corner_values`` ``(c, 3)`` (faces are runs of corners)."""
    import numpy as np
    face_start = np.asarray(face_start, dtype=np.int64)
    if len(face_start) == 0:
        return corner_values
    sizes = np.diff(np.append(face_start, len(corner_values)))
    sums = np.add.reduceat(corner_values, face_start, axis=0)
    return np.repeat(sums / sizes[:, None], sizes, axis=0)


def _corner_arrays(mesh, need_normals):
    """``(positions (n, 3), corner_vert (c,), face_start (f,), corner normals (c, 3) or None)``,
    through the raw attribute arrays where Blender has them."""
    import numpy as np

    from ..scene_read import _attribute
    positions = _attribute(mesh, "position", np.float32, 3)
    if positions is None:
        positions = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", positions)
    corner_vert = _attribute(mesh, ".corner_vert", np.int32)
    if corner_vert is None:
        corner_vert = np.empty(len(mesh.loops), dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", corner_vert)
    n_faces = len(mesh.polygons)
    if len(corner_vert) == 3 * n_faces:
        face_start = np.arange(0, len(corner_vert), 3)
    else:
        face_start = np.empty(n_faces, dtype=np.int32)
        mesh.polygons.foreach_get("loop_start", face_start)
    normals = None
    if need_normals:
        normals = np.empty(len(corner_vert) * 3, dtype=np.float32)
        mesh.corner_normals.foreach_get("vector", normals)
        normals = normals.reshape(-1, 3).astype(np.float64)
    return positions.reshape(-1, 3).astype(np.float64), corner_vert.astype(np.int64), face_start, normals


class UMBRA_OT_texture_material(bpy.types.Operator):
    """Give the selected meshes a material that shows an image through an Umbra UV layer"""

    bl_idname = "umbra.texture_material"
    bl_label = "Texture Material"
    bl_options = {'REGISTER', 'UNDO'}

    layer: bpy.props.StringProperty(name="UV Layer", description="UV layer to read (default: the newest Umbra layer)")
    image: bpy.props.StringProperty(name="Image", description="Image to show (default: a generated UV grid)")

    @classmethod
    def poll(cls, context):
        if not _selected_meshes(context):
            cls.poll_message_set("Select the meshes to give the texture material")
            return False
        return True

    def execute(self, context):
        image = bpy.data.images.get(self.image) if self.image else _uv_grid()
        if image is None:
            self.report({'ERROR'}, f"No image named '{self.image}'")
            return {'CANCELLED'}
        chosen = []
        # Every mesh is checked before any is given the material.
        for obj in _selected_meshes(context):
            layers = [l.name for l in obj.data.uv_layers if l.name.startswith("Umbra ")]
            layer = self.layer or (layers[-1] if layers else "")
            if self.layer and layer not in obj.data.uv_layers:
                have = ", ".join(f"'{n}'" for n in layers) or "none (run Bake UV first)"
                self.report({'ERROR'}, f"'{obj.name}' has no UV layer '{self.layer}'; its Umbra UV layers: {have}")
                return {'CANCELLED'}
            if not layer:
                self.report({'ERROR'}, f"'{obj.name}' has no Umbra UV layer: run Bake UV first")
                return {'CANCELLED'}
            chosen.append((obj, layer))
        for obj, layer in chosen:
            mat = _material(layer, image)
            if obj.data.materials:
                obj.data.materials[0] = mat
            else:
                obj.data.materials.append(mat)
        self.report({'INFO'}, f"Texture material with '{image.name}'")
        return {'FINISHED'}


def _uv_grid():
    image = bpy.data.images.get("Umbra UV Grid")
    if image is None:
        image = bpy.data.images.new("Umbra UV Grid", 1024, 1024)
        image.generated_type = 'UV_GRID'
    return image


def _material(layer, image):
    name = f"Umbra Texture: {layer}: {image.name}"
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    from .. import compat
    tree = compat.node_tree(mat)
    nodes, links = tree.nodes, tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    emit = nodes.new("ShaderNodeEmission")
    tex = nodes.new("ShaderNodeTexImage")
    uvmap = nodes.new("ShaderNodeUVMap")
    uvmap.uv_map = layer
    tex.image = image
    links.new(uvmap.outputs["UV"], tex.inputs["Vector"])
    links.new(tex.outputs["Color"], emit.inputs["Color"])
    links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat
