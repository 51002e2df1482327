"""Reading Blender data into the numpy arrays that addon.core works on."""
import numpy as np

#: Names of the collections that hold Umbra's outputs; scene readers skip them.
OUTPUT_COLLECTIONS = ("Umbra Shadows",)


def matrix_to_numpy(matrix):
    """A mathutils Matrix as ``(4, 4) float64``."""
    return np.array(matrix, dtype=np.float64)


def is_umbra_output(obj):
    return "umbra_kind" in obj.keys()


def render_meshes(scene, view_layer=None):
    """Mesh objects that a render of ``scene`` shows, Umbra's own outputs left out."""
    view_layer = view_layer or scene.view_layers[0]
    return [o for o in view_layer.objects
            if o.type == 'MESH' and not o.hide_render and not is_umbra_output(o)]


def world_triangles(obj, depsgraph):
    """The evaluated mesh of ``obj`` (modifiers applied) in world space.

    Returns ``(vertices (n, 3) float64, faces (m, 3) int64)``.
    """
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        co = np.empty(len(mesh.vertices) * 3, dtype=np.float64)
        mesh.vertices.foreach_get("co", co)
        tri = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", tri)
        matrix = matrix_to_numpy(evaluated.matrix_world)
    finally:
        evaluated.to_mesh_clear()
    vertices = co.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    return vertices, tri.reshape(-1, 3).astype(np.int64)


def merged_triangles(objects, depsgraph):
    """Triangles of several objects in one array.

    Returns ``(vertices (n, 3), faces (m, 3), owner (m,) int64)`` where ``owner`` is the
    index into ``objects`` of each face's object.
    """
    vertices, faces, owner, offset = [], [], [], 0
    for i, obj in enumerate(objects):
        v, f = world_triangles(obj, depsgraph)
        vertices.append(v)
        faces.append(f + offset)
        owner.append(np.full(len(f), i, dtype=np.int64))
        offset += len(v)
    if not objects:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(owner)


def light_of(obj):
    """The core Light for a Blender light object: suns are directions, others points."""
    from .core.geometry import Light
    matrix = matrix_to_numpy(obj.matrix_world)
    if obj.data.type == 'SUN':
        # A sun shines along its local -Z; the lesson's L points back at the light.
        return Light.sun(matrix[:3, 2])
    return Light.point(matrix[:3, 3])


def render_size(scene):
    """Pixel size ``(width, height)`` of the scene's render."""
    r = scene.render
    return (max(1, int(r.resolution_x * r.resolution_percentage / 100)),
            max(1, int(r.resolution_y * r.resolution_percentage / 100)))


def camera_matrix(scene, depsgraph, size=None):
    """World-to-clip matrix ``(4, 4)`` of the scene camera, Blender's own camera model
    (sensor fit, shift, clipping, pixel aspect) for an image of ``size`` pixels."""
    width, height = size or render_size(scene)
    cam = scene.camera.evaluated_get(depsgraph)
    projection = cam.calc_matrix_camera(depsgraph, x=width, y=height,
                                        scale_x=scene.render.pixel_aspect_x,
                                        scale_y=scene.render.pixel_aspect_y)
    return matrix_to_numpy(projection) @ matrix_to_numpy(cam.matrix_world.inverted())


def first_light(scene):
    for obj in scene.objects:
        if obj.type == 'LIGHT':
            return obj
    return None


def chosen_light(scene):
    """The light in the Umbra settings, or the scene's first light."""
    light = scene.umbra.light
    return light if light is not None and light.name in scene.objects else first_light(scene)


def flat_upward_plane(obj, depsgraph):
    """The world plane of a flat mesh whose faces look up (+Z), else None."""
    from .core.errors import UmbraError
    from .core.geometry import fit_plane
    vertices, faces = world_triangles(obj, depsgraph)
    if len(faces) == 0:
        return None
    try:
        plane = fit_plane(vertices[np.unique(faces)], up=_mean_normal(vertices, faces))
    except UmbraError:
        return None
    return plane if plane.normal[2] > 1e-6 else None


def _mean_normal(vertices, faces):
    from .core.geometry import face_normals
    return face_normals(vertices, faces).sum(axis=0)


def ground_plane(obj, depsgraph):
    """The plane of ``obj``, oriented to the side its faces look at.

    Raises NotPlanarError or DegenerateInputError with a message for the user.
    """
    from .core.geometry import fit_plane
    vertices, faces = world_triangles(obj, depsgraph)
    if len(faces) == 0:
        from .core.errors import DegenerateInputError
        raise DegenerateInputError(f"The ground '{obj.name}' has no faces.")
    used = vertices[np.unique(faces)]
    return fit_plane(used, up=_mean_normal(vertices, faces)), used


def default_ground(scene, depsgraph):
    """The lowest flat mesh facing up, or None."""
    best, best_height = None, np.inf
    for obj in render_meshes(scene):
        if len(obj.data.polygons) == 0:
            continue
        plane = flat_upward_plane(obj, depsgraph)
        if plane is None:
            continue
        height = float(matrix_to_numpy(obj.matrix_world)[2, 3])
        if plane.normal[2] > 0.5:
            # Height of the plane at the object's origin, robust to where the origin is.
            height = plane.offset / plane.normal[2]
        if height < best_height:
            best, best_height = obj, height
    return best


def chosen_ground(scene, depsgraph):
    ground = scene.umbra.ground
    if ground is not None and ground.name in scene.objects:
        return ground
    return default_ground(scene, depsgraph)


def chosen_casters(context, ground):
    """Selected meshes, or every rendered mesh but the ground."""
    scene = context.scene
    selected = [o for o in getattr(context, "selected_objects", []) or []
                if o.type == 'MESH' and o != ground and not is_umbra_output(o)]
    if selected:
        return selected
    return [o for o in render_meshes(scene, context.view_layer) if o != ground]
