"""Each method's shadow mask from the scene camera, computed from the method's own
outputs in the scene.  Shared by ``umbra.render_mask`` and the pipeline."""
import numpy as np

from . import compat, scene_read
from .core.raster import rasterize, to_clip


def _outputs(kind):
    import bpy
    return [o for o in bpy.data.objects if o.get("umbra_kind") == kind]


def refuse_camera_inside(scene, depsgraph, method):
    """CameraPlacementError, naming the mesh, when the scene camera is inside a closed mesh:
    ``method`` draws the wrong shadows from there (issue 16)."""
    from .core.errors import CameraPlacementError
    problem = scene_read.placement(scene, depsgraph).camera_inside_problem(scene.camera.name, method)
    if problem:
        raise CameraPlacementError(problem)


def refuse_light_on(scene, depsgraph):
    """LightPlacementError when the chosen point light lies on a caster's surface (see
    addon.operators.common.light_on_problem), for the methods built without an operator."""
    from .core.errors import LightPlacementError
    light = scene_read.chosen_light(scene)
    if light is not None and light.data.type != 'SUN':
        problem = scene_read.placement(scene, depsgraph, light).light_on_problem(light.name)
        if problem:
            raise LightPlacementError(problem)


def ground_plane_mask(scene, depsgraph, size=None):
    """``(h, w) bool``: where the camera sees a ground-shadow mesh in front of the scene.

    Only the faces that reach into the shadows' screen box are drawn (with the shadows):
    a face that covers a pixel there is one of them, so every pixel of the box sees the
    same faces in the same order as with the whole scene, and no pixel outside the box
    shows a shadow.  A dense caster beside its shadow is mostly elsewhere on screen."""
    from .core.ground_kernels import faces_reaching_window
    from .core.tolerance import TOL
    from .operators.ground_shadow import SHADOW_KIND
    refuse_camera_inside(scene, depsgraph, "the ground-plane mask")
    # One set of the scene's names: `name in scene.objects` walks the scene's objects
    # each time, which made this quadratic in the number of casters.
    in_scene = {o.name for o in scene.objects}
    shadows = [o for o in _outputs(SHADOW_KIND) if o.name in in_scene]
    objects = scene_read.camera_meshes(scene) + shadows
    width, height = size or scene_read.render_size(scene)
    vertices, faces, owners = scene_read.merged_triangles(objects, depsgraph)
    clip = to_clip(scene_read.camera_matrix(scene, depsgraph, (width, height)), vertices)
    first = len(objects) - len(shadows)
    reaching = faces_reaching_window(clip, faces, owners >= first, width, height, TOL.zero)
    drawn = np.arange(len(faces)) if reaching is None else np.flatnonzero(reaching)
    if len(drawn) == 0:
        return np.zeros((height, width), dtype=bool), {}
    raster = rasterize(clip, faces[drawn], width, height)
    owner = np.where(raster.covered, owners[drawn[np.maximum(raster.face, 0)]], -1)
    return owner >= first, {}


def read_volumes(obj, depsgraph):
    """The ``[(source, ShadowVolume)]`` an ``umbra.shadow_volume`` output object holds,
    read back from its mesh (world space, the object's transform applied).  Only for
    volumes whose arrays this session no longer has (see :func:`scene_volumes`); reads
    the one mesh of every caster's volume, and the one-volume meshes of older files."""
    from .core.geometry import Plane
    from .core.shadow_volume import ShadowVolume
    data = obj.data
    n = len(data.vertices)
    positions, faces, _ = scene_read.mesh_triangles(data)
    xyz, w = positions, np.ones(n, dtype=np.float32)
    if "umbra_w" in data.attributes and "umbra_xyz" in data.attributes:
        xyz = np.empty(n * 3, dtype=np.float32)
        data.attributes["umbra_xyz"].data.foreach_get("vector", xyz)
        data.attributes["umbra_w"].data.foreach_get("value", w)
    homogeneous = np.column_stack([xyz.reshape(-1, 3), w]).astype(np.float64)
    matrix = scene_read.matrix_to_numpy(obj.matrix_world)
    moved = not np.allclose(matrix, np.eye(4))
    if moved:
        # A moved volume's far plane is not worked out again; it just goes unused.
        homogeneous = homogeneous @ matrix.T
    if "umbra_sources" not in data:
        far = data.get("umbra_far_plane")
        far = Plane(np.array(far[:3], dtype=np.float64), float(far[3])) \
            if far is not None and len(far) == 4 and not moved else None
        return [(str(obj.get("umbra_source", "")),
                 ShadowVolume(homogeneous, faces, int(data.get("umbra_n_cap", 0)), str(data.get("umbra_path", "")),
                              0, far))]
    sources = [str(s) for s in data["umbra_sources"]]
    source = np.empty(len(data.polygons), dtype=np.int32)
    data.attributes["umbra_source"].data.foreach_get("value", source)
    if len(faces) != len(source):
        source = source[scene_read.triangle_polygons(data)]
    n_cap, paths = list(data["umbra_n_cap"]), [str(p) for p in data["umbra_path"]]
    planes = np.asarray(list(data["umbra_far_plane"]), dtype=np.float64).reshape(-1, 4)
    order = np.argsort(source, kind="stable")
    bounds = np.searchsorted(source[order], np.arange(len(sources) + 1))
    out = []
    for k, name in enumerate(sources):
        own = faces[order[bounds[k]:bounds[k + 1]]]
        if not len(own):
            continue
        first, last = int(own.min()), int(own.max()) + 1
        far = None if moved or not np.any(planes[k, :3]) else Plane(planes[k, :3].copy(), float(planes[k, 3]))
        out.append((name, ShadowVolume(homogeneous[first:last], own - first, int(n_cap[k]), paths[k], 0, far)))
    return out


def scene_volumes(scene, depsgraph):
    """``[(source, ShadowVolume)]`` of the scene's ``umbra.shadow_volume`` outputs: the
    arrays the build made, as it made them, when this session built them (the mask
    never reads its volumes back from the meshes they are shown as), else read from the
    mesh (a file opened again, an undo past the last build)."""
    from .operators.shadow_volume import VOLUME_KIND, built_volumes
    out = []
    for obj in _outputs(VOLUME_KIND):
        if obj.name not in scene.objects:
            continue
        got = built_volumes(obj)
        out += got if got is not None else read_volumes(obj, depsgraph)
    return out


def _grazing(meshes, vertices, faces, light, face_map):
    """``(m,) bool``: the faces seen in ``face_map`` that may hold terminator points (a
    superset of _terminator's candidates: turned towards the light by less than twice the
    widest cutoff, with a margin for a near light; only the seen faces are worked out)."""
    shown = np.zeros(len(faces), dtype=bool)
    shown[face_map[face_map >= 0]] = True
    seen = np.flatnonzero(shown)
    f = faces[seen]
    a, b, c = vertices[f[:, 0]], vertices[f[:, 1]], vertices[f[:, 2]]
    ng = np.cross(b - a, c - a)
    ng /= np.maximum(np.sqrt(np.einsum("ij,ij->i", ng, ng))[:, None], 1e-300)
    # (The centre as a sum of rows: numpy's mean down the corners' axis is slower.)
    ngl = np.einsum("ij,ij->i", ng, light.directions_to_light((a + b + c) / 3.0))
    widest = max([compat.terminator_offset(obj) for obj in meshes], default=0.0)
    out = np.zeros(len(faces), dtype=bool)
    out[seen] = ngl < 2 * widest + 0.1
    return out


def _unproject_pixels(matrix, depth, size, pix):
    """World points ``(k, 3)`` of pixels ``pix`` (flat indices) at their depth."""
    from .core.projection import apply_homogeneous
    width, height = size
    rows, cols = np.divmod(pix, width)
    ndc = np.column_stack([(cols + 0.5) / width * 2 - 1, 1 - (rows + 0.5) / height * 2,
                           np.asarray(depth).reshape(-1)[pix]])
    world = apply_homogeneous(np.linalg.inv(matrix), ndc)
    return world[:, :3] / world[:, 3:]


def _smooth(obj):
    """True when some face of the object is smooth-shaded (or it is not a mesh)."""
    if obj.type != 'MESH':
        return True
    sharp = obj.data.attributes.get("sharp_face")
    if sharp is None:
        return len(obj.data.polygons) > 0
    values = np.empty(len(sharp.data), dtype=bool)
    sharp.data.foreach_get("value", values)
    return not values.all()


def _terminator(meshes, depsgraph, vertices, faces, owners, face_of_pixel, points, light):
    """Cycles' shadow-terminator offset at the camera's visible points (see
    addon.core.terminator): ``(lifted (k, 3), amount (k,))`` for points ``(k, 3)`` on
    faces ``face_of_pixel`` ``(k,)`` of the merged ``faces``, worked out at every point
    (no budget: the rays from them go to addon.core.ray_query, whose cost grows with
    the points plus the triangles)."""
    from .core.terminator import terminator_offset
    lifted, amount = points.copy(), np.zeros(len(points))
    # Flat-shaded objects have nothing to lift (their smooth normals are the face normals).
    cutoffs = np.array([compat.terminator_offset(obj) if _smooth(obj) else 0.0 for obj in meshes])
    if not len(meshes) or not (cutoffs > 0).any():
        return lifted, amount
    # A point is lifted (amount > 0) only where its shading normal faces the light and
    # its face is turned towards the light by less than twice the cutoff (see
    # core.terminator).  A face turned away from the light is still lit where one of its
    # corner normals leans past the horizon, which on a coarse smooth mesh (an octahedron
    # leans its normals 55 degrees) can be a face turned 130 degrees away: no bound on
    # the lean is assumed, the normals decide.  Each face the pixels show is tested first
    # against twice the cutoff, with the most its points' directions to the light can
    # differ from its centre's (none for a sun), so only its pixels are worked out.
    shown = np.zeros(len(faces), dtype=bool)
    shown[face_of_pixel] = True
    seen = np.flatnonzero(shown & (cutoffs[owners] > 0))
    tri = vertices[faces[seen]]
    ng = _unit_normals(tri)
    centre = tri.mean(axis=1)
    ngl = np.einsum("ij,ij->i", ng, light.directions_to_light(centre))
    slack = 0.0
    if light.kind != "SUN":
        # |u(p) - u(c)| <= 2 |p - c| / |L - c| for unit vectors u(x) towards L.
        radius = 1.01 * np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1) + 1e-12
        dist = np.linalg.norm(light.vector - centre, axis=1)
        slack = np.where(dist > 2 * radius, 2 * radius / np.maximum(dist, 1e-300), np.inf)
    c = cutoffs[owners[seen]]
    maybe = np.zeros(len(faces), dtype=bool)
    maybe[seen] = ngl - slack < 2 * c
    pix = np.flatnonzero(maybe[face_of_pixel])
    tri = vertices[faces[face_of_pixel[pix]]]
    ng = _unit_normals(tri)
    to_light = light.directions_to_light(points[pix])
    cut = cutoffs[owners[face_of_pixel[pix]]]
    ngl = np.einsum("ij,ij->i", ng, to_light)
    near = (ngl < 2 * cut) & (cut > 0)
    cand = pix[near]
    if len(cand) == 0:
        return lifted, amount
    tri, to_light = tri[near], to_light[near]
    from .scene_batch import corner_normals
    starts = np.searchsorted(owners, np.arange(len(meshes)))
    # Corner normals of the objects that hold candidates only, all of them in one batch.
    own = owners[face_of_pixel[cand]]
    normals = corner_normals(meshes, depsgraph, own, face_of_pixel[cand] - starts[own])
    # Each object has its own cutoff (its shadow_terminator_geometry_offset).
    cand_cut = cutoffs[owners[face_of_pixel[cand]]]
    for cutoff in np.unique(cand_cut):
        sub = np.flatnonzero(cand_cut == cutoff)
        sel = cand[sub]
        lifted[sel], amount[sel] = terminator_offset(points[sel], tri[sub], normals[sub], to_light[sub], cutoff)
    return lifted, amount


def _lifted_shadow_rays(lifted, light, vertices, faces):
    """``(k,) bool``: the shadow ray from each lifted terminator point ``(k, 3)`` towards
    ``light`` meets one of the casters' ``faces`` ``(m, 3)``.  Cycles starts the whole
    shadow ray at the lifted point, so every caster is tested from there, the point's own
    object and the others alike: on small objects packed close, a neighbour's shadow edge
    passes between a point and its lift often enough to matter."""
    from .core.terminator import occluded
    to_light = light.directions_to_light(lifted)
    dist = (np.linalg.norm(light.vector - lifted, axis=1) if light.kind == "POINT"
            else np.full(len(lifted), np.inf))
    scale = float(np.abs(vertices).max()) + 1.0 if len(vertices) else 1.0
    return occluded(lifted, to_light, dist, vertices, faces, scale=scale)


def _caster_triangles(scene, depsgraph, meshes, vertices, faces, owners):
    """The shadow casters' triangles ``(vertices, faces)``: taken from the merged
    ``meshes`` a mask already holds when they include every caster, else merged."""
    casters = scene_read.shadow_meshes(scene)
    held = {o.name for o in meshes}
    if all(o.name in held for o in casters):
        casts = np.array([scene_read.casts_shadow(o) for o in meshes], dtype=bool)
        return vertices, (faces if casts.all() else faces[casts[owners]])
    v, f, _ = merged_once(casters, depsgraph)
    return v, f


def _unit_normals(tri):
    """Unit geometric normals ``(k, 3)`` of triangles ``(k, 3, 3)``."""
    ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return ng / np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-300)


def shadow_volume_mask(scene, depsgraph, size=None, mode="auto"):
    """``(h, w) bool``: visible points inside some shadow volume, by the +1/-1 count.

    Near a smooth surface's terminator, where Cycles lifts shadow rays off the triangle
    (addon.core.terminator), a ray from the lifted point to the light decides instead of
    the count (every caster tested from there, as Cycles does).  Returns the mask and ``{"count": ..., "terminator":
    ...}``: the count each volume was given, and how terminator points were resolved.
    """
    from .core.shadow_volume import count_volumes
    size = size or scene_read.render_size(scene)
    built = scene_volumes(scene, depsgraph)
    volumes = [v for _, v in built]
    meshes = scene_read.camera_meshes(scene)
    vertices, faces, owners = scene_read.merged_triangles(meshes, depsgraph)
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    raster = rasterize(to_clip(matrix, vertices), faces, size[0], size[1])
    covered = raster.covered.reshape(-1)
    light = scene_read.light_of(scene_read.chosen_light(scene), depsgraph)
    # Only pixels of faces near grazing to the light can be in a terminator band.
    grazing = _grazing(meshes, vertices, faces, light, raster.face)
    pix = np.flatnonzero(covered & grazing[np.maximum(raster.face.reshape(-1), 0)])
    face_of_pixel = raster.face.reshape(-1)[pix]
    points = _unproject_pixels(matrix, raster.depth, size, pix)
    lifted, amount = _terminator(meshes, depsgraph, vertices, faces, owners, face_of_pixel, points, light)
    band = np.flatnonzero(amount > 0)
    # In the band the shadow ray starts at the lifted point, for every caster (see
    # _lifted_shadow_rays): a ray decides there, not the volumes' count at the surface.
    count, used = count_volumes(volumes, matrix, raster.depth, size[0], size[1], mode)
    shadow = (count.reshape(-1) > 0)
    if len(band):
        shadow[pix[band]] = _lifted_shadow_rays(
            lifted[band], light, *_caster_triangles(scene, depsgraph, meshes, vertices, faces, owners))
    shadow &= covered
    kinds = sorted(set(used) - {"none"})
    return shadow.reshape(size[1], size[0]), {"count": kinds[0] if len(kinds) == 1 else "+".join(kinds) or "none",
                                              "terminator": "ray", "terminator_points": int(np.sum(amount > 0))}


def shadow_map_pass1(scene, depsgraph, resolution=None, near=None):
    """Pass 1 of the shadow map of the chosen light: ``(light, ShadowMap)``.

    Orthographic and fitted to the scene's bounds for a sun, perspective for a spot
    (narrower than 160 degrees), a cube map for a point light (or a wider spot), whose
    faces get half the resolution each.  Resolution 0 (the default setting) sizes the
    map from what the scene camera sees (addon.core.shadow_map.receiver_pixels and
    map_resolution, for the Auto target IoU); the map's ``note`` says what was chosen.
    A resolution whose map would not fit the memory budget is refused, never capped.
    """
    from .core.shadow_map import cube_views, render_map, spot_view, sun_view
    from .map_view import resolution_from_view
    refuse_light_on(scene, depsgraph)
    light_obj = scene_read.chosen_light(scene)
    light = scene_read.light_of(light_obj, depsgraph)
    settings = scene.umbra
    resolution = int(resolution if resolution is not None else settings.map_resolution)
    meshes = scene_read.shadow_meshes(scene)
    boxes = scene_read.scene_boxes(scene, depsgraph)
    points = np.concatenate(list(boxes.values()))
    cone = scene_read.spot_cone(light_obj, depsgraph)

    def views_at(r):
        if light.kind == "SUN":
            return [sun_view(light, points, r)]
        if cone is not None and cone[1] < np.radians(80.0):
            return [spot_view(light, cone[0], cone[1], points, r, near)]
        # Six faces of half the resolution hold 1.5 times the texels of one full map.
        return cube_views(light, points, max(256, r // 2), near)

    note = ""
    if resolution <= 0:
        resolution, note = resolution_from_view(scene, depsgraph, views_at(1024), settings.auto_target_iou)
    views = views_at(resolution)
    vertices, faces, _ = merged_once(meshes, depsgraph)
    return light, render_map(views, vertices, faces, note)


def merged_once(meshes, depsgraph):
    """``scene_read.merged_triangles(meshes, depsgraph)``, merged once per
    ``scene_read.reading_once`` block for the same list of source objects (read-only
    arrays then): the shadow map's pass 1, its mask and the map's default resolution
    usually read the same meshes, whose merge at a million triangles costs about a tenth
    of a Cycles sample."""
    if any(scene_read.is_umbra_output(o) for o in meshes):
        return scene_read.merged_triangles(meshes, depsgraph)
    return scene_read.reading_once.kept(("merged", tuple(o.as_pointer() for o in meshes)),
                                        lambda: scene_read.merged_triangles(meshes, depsgraph))


def shadow_map_mask(scene, depsgraph, light, shadow_map, size=None):
    """``(h, w) bool``: pass 2, each visible camera point looked up in ``shadow_map``.
    The info holds the map's kind and the resolution it was rendered at (and, when it
    was sized from the view, how)."""
    from .core.shadow_map import lookup
    refuse_camera_inside(scene, depsgraph, "the shadow map")
    size = size or scene_read.render_size(scene)
    settings = scene.umbra
    meshes = scene_read.camera_meshes(scene)
    vertices, faces, owners = merged_once(meshes, depsgraph)
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    raster = rasterize(to_clip(matrix, vertices), faces, size[0], size[1])
    covered = raster.covered.reshape(-1)
    pix = np.flatnonzero(covered)
    points = _unproject(matrix, raster.depth, size, pix)
    face_of_pixel = raster.face.reshape(-1)[pix]
    # Normals of the faces the camera sees, once per face rather than once per pixel:
    # the faces marked in a table of all faces (np.unique's sorted faces and inverse,
    # without its sort of every pixel).
    shown = np.zeros(len(faces), dtype=bool)
    shown[face_of_pixel] = True
    seen = np.flatnonzero(shown)
    slot = np.empty(len(faces), dtype=np.int64)
    slot[seen] = np.arange(len(seen))
    which = slot[face_of_pixel]
    f = faces[seen]
    normals = np.cross(vertices[f[:, 1]] - vertices[f[:, 0]], vertices[f[:, 2]] - vertices[f[:, 0]])[which]
    # Near a smooth terminator, look the map up where Cycles starts its shadow ray.
    lifted, _ = _terminator(meshes, depsgraph, vertices, faces, owners, face_of_pixel, points, light)
    lit = lookup(shadow_map, lifted, normals, light, bias=settings.map_bias,
                 slope=settings.map_slope_bias, kernel=settings.map_kernel)
    shadow = np.zeros(size[0] * size[1], dtype=bool)
    shadow[covered] = lit < 0.5
    views = shadow_map.views
    kind = "ortho" if views[0].ortho else ("cube" if len(views) == 6 else "perspective")
    info = {"map": kind, "resolution": int(views[0].resolution * (2 if len(views) == 6 else 1))}
    if shadow_map.note:
        info["resolution_from"] = shadow_map.note
    return shadow.reshape(size[1], size[0]), info


def _unproject(matrix, depth, size, pix=None):
    """World points ``(k, 3)`` of the pixel centres ``pix`` (flat indices; every pixel,
    ``(h * w, 3)``, when None) at their depth."""
    from .core.raster import unproject
    width, height = size
    pix = np.arange(width * height) if pix is None else pix
    return unproject(np.linalg.inv(matrix), depth, pix, width, height)


def scanline_preprocess(scene, depsgraph):
    """The scan-line method's light-centred preprocessing of the rendered scene:
    ``(light, vertices, faces, owners, pairs)`` (see addon.core.scanline.scanline_pairs)."""
    from .core.scanline import scanline_pairs
    refuse_light_on(scene, depsgraph)
    light = scene_read.light_of(scene_read.chosen_light(scene), depsgraph)
    meshes = scene_read.render_meshes(scene)
    vertices, faces, owners = scene_read.merged_triangles(meshes, depsgraph)
    # An object Cycles' shadow rays pass through shadows nothing.
    casts = np.array([scene_read.casts_shadow(o) for o in meshes], dtype=bool)
    pairs = scanline_pairs(vertices, faces, light, owners if len(meshes) else None, casts)
    return light, vertices, faces, owners, pairs


def scanline_mask(scene, depsgraph, prepared, size=None):
    """``(h, w) bool`` shadow mask and the shaded image of the scan-line renderer, from the
    output of :func:`scanline_preprocess`: ``(shadow, info, shaded)``.

    Near a smooth terminator (addon.core.terminator) a ray from the lifted point decides,
    every caster tested from there as Cycles does; elsewhere each object's projected
    shadows count, its own included.
    """
    from .core.scanline import scanline_render
    refuse_camera_inside(scene, depsgraph, "the scan-line method")
    size = size or scene_read.render_size(scene)
    light, vertices, faces, owners, pairs = prepared
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    meshes = scene_read.render_meshes(scene)
    seen = np.array([scene_read.seen_by_camera(o) for o in meshes], dtype=bool)
    drawn = seen[owners] if len(meshes) and not seen.all() else None
    image = scanline_render(matrix, vertices, faces, size[0], size[1], light, pairs, owners, drawn=drawn)
    flat_face = image.face.reshape(-1)
    # Only faces near grazing to the light can be in a terminator band (see _terminator):
    # work out points for their pixels alone.
    grazing = _grazing(meshes, vertices, faces, light, image.face)
    pix = np.flatnonzero((flat_face >= 0) & grazing[np.maximum(flat_face, 0)])
    face_of_pixel = flat_face[pix]
    shadow = (image.shadow | image.shadow_own).reshape(-1)
    if len(pix):
        masked = np.full(flat_face.size, -1, dtype=np.int64)
        masked[pix] = flat_face[pix]
        masked = masked.reshape(image.face.shape)
        raster_depth = _face_depth(matrix, vertices, faces, masked, size)
        points = _unproject_pixels(matrix, raster_depth, size, pix)
        lifted, amount = _terminator(meshes, depsgraph, vertices, faces, owners, face_of_pixel, points, light)
        sel = np.flatnonzero(amount > 0)
        if len(sel):
            # In the band the ray from the lifted point decides, for every caster.
            shadow[pix[sel]] = _lifted_shadow_rays(
                lifted[sel], light, *_caster_triangles(scene, depsgraph, meshes, vertices, faces, owners))
    shadow = shadow.reshape(image.shadow.shape)
    # The pairs of the polygons the view shows: the only lists the render reads.
    info = {"pairs": int(image.pairs), "polygons": int(len(faces)), "polygons_seen": int(image.seen),
            "shadow_projections": image.shadow_triangles}
    return shadow, info, image.shaded


def _face_depth(matrix, vertices, faces, face_map, size):
    """NDC depth at each pixel centre of the face ``face_map`` shows (1.0 where empty)."""
    width, height = size
    rows, cols = np.nonzero(face_map >= 0)
    depth = np.ones((height, width))
    if len(rows) == 0:
        return depth
    from .core.projection import apply_homogeneous
    tri = faces[face_map[rows, cols]]
    # The pixel's ray meets the face's plane: solve in clip space, per pixel.
    ndc_x = (cols + 0.5) / width * 2 - 1
    ndc_y = 1 - (rows + 0.5) / height * 2
    a, b, c = vertices[tri[:, 0]], vertices[tri[:, 1]], vertices[tri[:, 2]]
    n = np.cross(b - a, c - a)
    inv = np.linalg.inv(matrix)
    near = np.column_stack([ndc_x, ndc_y, -np.ones(len(rows)), np.ones(len(rows))]) @ inv.T
    far = np.column_stack([ndc_x, ndc_y, np.ones(len(rows)), np.ones(len(rows))]) @ inv.T
    p0, p1 = near[:, :3] / near[:, 3:], far[:, :3] / far[:, 3:]
    d = p1 - p0
    t = np.einsum("ij,ij->i", n, a - p0) / np.where(np.abs(np.einsum("ij,ij->i", n, d)) > 1e-300,
                                                    np.einsum("ij,ij->i", n, d), 1e-300)
    hit = p0 + t[:, None] * d
    h = apply_homogeneous(matrix, hit)
    depth[rows, cols] = h[:, 2] / h[:, 3]
    return depth
