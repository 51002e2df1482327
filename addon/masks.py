"""Each method's shadow mask from the scene camera, computed from the method's own
outputs in the scene.  Shared by ``umbra.render_mask`` and the pipeline."""
import numpy as np

from . import scene_read
from .camera_view import camera_raster
from .core.raster import rasterize, to_clip


def _outputs(kind):
    import bpy
    return [o for o in bpy.data.objects if o.get("umbra_kind") == kind]


def ground_plane_mask(scene, depsgraph, size=None):
    """``(h, w) bool``: where the camera sees a ground-shadow mesh in front of the scene."""
    from .operators.ground_shadow import SHADOW_KIND
    shadows = [o for o in _outputs(SHADOW_KIND) if o.name in scene.objects]
    objects = scene_read.render_meshes(scene) + shadows
    _, owner = camera_raster(scene, depsgraph, objects, size)
    return owner >= len(objects) - len(shadows), {}


def read_volume(obj, depsgraph):
    """The ``ShadowVolume`` an ``umbra.shadow_volume`` output object holds."""
    from .core.shadow_volume import ShadowVolume
    data = obj.data
    n = len(data.vertices)
    xyz = np.empty(n * 3, dtype=np.float32)
    w = np.empty(n, dtype=np.float32)
    data.attributes["umbra_xyz"].data.foreach_get("vector", xyz)
    data.attributes["umbra_w"].data.foreach_get("value", w)
    _, faces, _ = scene_read.mesh_triangles(data)
    homogeneous = np.column_stack([xyz.reshape(-1, 3), w]).astype(np.float64)
    matrix = scene_read.matrix_to_numpy(obj.matrix_world)
    if not np.allclose(matrix, np.eye(4)):
        homogeneous = homogeneous @ matrix.T
    return ShadowVolume(homogeneous, faces, int(data.get("umbra_n_cap", 0)), str(data.get("umbra_path", "")), 0)


def shadow_volume_mask(scene, depsgraph, size=None, mode="auto"):
    """``(h, w) bool``: visible points inside some shadow volume, by the +1/-1 count.

    Returns the mask and ``{"count": ...}``, the count each volume was given.
    """
    from .core.shadow_volume import count_volumes, self_shadow_skip
    from .core.silhouette import facing_sign
    from .operators.shadow_volume import VOLUME_KIND
    size = size or scene_read.render_size(scene)
    outputs = [o for o in _outputs(VOLUME_KIND) if o.name in scene.objects]
    volumes = [read_volume(o, depsgraph) for o in outputs]
    meshes = scene_read.render_meshes(scene)
    vertices, faces, owners = scene_read.merged_triangles(meshes, depsgraph)
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    raster = rasterize(to_clip(matrix, vertices), faces, size[0], size[1])
    owner = np.where(raster.covered, owners[np.maximum(raster.face, 0)] if len(owners) else -1, -1)
    light = scene_read.light_of(scene_read.chosen_light(scene), depsgraph)
    # Only the faces the camera sees need their facing.
    seen = np.unique(raster.face[raster.covered])
    facing = np.ones(len(faces), dtype=np.int8)
    facing[seen] = facing_sign(vertices, faces[seen], light)
    names = [m.name for m in meshes]
    skip = [self_shadow_skip(owner, facing, raster.face, names.index(o["umbra_source"]))
            if o.get("umbra_source") in names else None for o in outputs]
    count, used = count_volumes(volumes, matrix, raster.depth, size[0], size[1], mode, skip)
    kinds = sorted(set(used) - {"none"})
    return raster.covered & (count > 0), {"count": kinds[0] if len(kinds) == 1 else "+".join(kinds) or "none"}


def shadow_map_pass1(scene, depsgraph, resolution=None, near=None):
    """Pass 1 of the shadow map of the chosen light: ``(light, ShadowMap)``.

    Orthographic and fitted to the scene's bounds for a sun, perspective for a spot
    (narrower than 160 degrees), a cube map for a point light (or a wider spot).
    """
    from .core.shadow_map import cube_views, render_map, spot_view, sun_view
    light_obj = scene_read.chosen_light(scene)
    light = scene_read.light_of(light_obj, depsgraph)
    resolution = resolution or scene.umbra.map_resolution
    meshes = scene_read.render_meshes(scene)
    boxes = scene_read.scene_boxes(scene, depsgraph)
    points = np.concatenate(list(boxes.values()))
    cone = scene_read.spot_cone(light_obj, depsgraph)
    if light.kind == "SUN":
        views = [sun_view(light, points, resolution)]
    elif cone is not None and cone[1] < np.radians(80.0):
        views = [spot_view(light, cone[0], cone[1], points, resolution, near)]
    else:
        views = cube_views(light, points, resolution, near)
    vertices, faces, _ = scene_read.merged_triangles(meshes, depsgraph)
    return light, render_map(views, vertices, faces)


def shadow_map_mask(scene, depsgraph, light, shadow_map, size=None):
    """``(h, w) bool``: pass 2, each visible camera point looked up in ``shadow_map``."""
    from .core.shadow_map import lookup
    size = size or scene_read.render_size(scene)
    settings = scene.umbra
    meshes = scene_read.render_meshes(scene)
    vertices, faces, _ = scene_read.merged_triangles(meshes, depsgraph)
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    raster = rasterize(to_clip(matrix, vertices), faces, size[0], size[1])
    covered = raster.covered.reshape(-1)
    points = _unproject(matrix, raster.depth, size)[covered]
    # Normals of the faces the camera sees, once per face rather than once per pixel.
    seen, which = np.unique(raster.face.reshape(-1)[covered], return_inverse=True)
    f = faces[seen]
    normals = np.cross(vertices[f[:, 1]] - vertices[f[:, 0]], vertices[f[:, 2]] - vertices[f[:, 0]])[which]
    lit = lookup(shadow_map, points, normals, light, bias=settings.map_bias,
                 slope=settings.map_slope_bias, kernel=settings.map_kernel)
    shadow = np.zeros(size[0] * size[1], dtype=bool)
    shadow[covered] = lit < 0.5
    views = shadow_map.views
    kind = "ortho" if views[0].ortho else ("cube" if len(views) == 6 else "perspective")
    return shadow.reshape(size[1], size[0]), {"map": kind}


def _unproject(matrix, depth, size):
    """World points ``(h * w, 3)`` of every pixel centre at its depth."""
    from .core.projection import apply_homogeneous
    width, height = size
    rows, cols = np.divmod(np.arange(width * height), width)
    ndc = np.column_stack([(cols + 0.5) / width * 2 - 1, 1 - (rows + 0.5) / height * 2,
                           np.asarray(depth).reshape(-1)])
    world = apply_homogeneous(np.linalg.inv(matrix), ndc)
    return world[:, :3] / world[:, 3:]
