"""The scene facts the automatic method choice (``addon.core.auto``) reads, gathered
from Blender: one pass over each rendered mesh's world triangles."""
import numpy as np

from . import compat, scene_read


def _planar(vertices, size):
    """``(loose, strict)``: the plane of a flat mesh's vertices
    (``addon.core.geometry.flat_plane``), and the same held to the planar tolerance of
    its longest side rather than its diagonal (None where not flat)."""
    from .core.geometry import flat_plane
    from .core.tolerance import TOL
    plane = flat_plane(vertices)
    strict = plane is not None and np.abs(plane.heights(vertices)).max() <= TOL.planar * max(size, 1e-30)
    return plane, (plane if strict else None)


def _edge_manifold(faces, face_edges=None):
    """True when no edge of ``faces`` ``(m, 3)`` joins more than two of them (``face_edges``,
    Blender's edge ids of the faces' sides, save the sort)."""
    if face_edges is not None:
        return bool(np.bincount(np.asarray(face_edges).reshape(-1)).max(initial=0) <= 2)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges[:, 0] * (int(faces.max()) + 1) + edges[:, 1], return_counts=True)
    return bool(counts.max(initial=0) <= 2)


def _light_boxes(parts, light):
    """2-D boxes ``(k, 2, 2)`` of each part's vertices as the light sees them (an
    orthographic view for a sun, a gnomonic one for a point light), or None where a part
    lies beside or behind a point light and no such view holds them all."""
    from .core.geometry import Plane
    if light.kind == 'SUN':
        plane = Plane.from_point_normal(np.zeros(3), light.vector)
        flat = [plane.to_2d(p) for p in parts]
    else:
        centre = np.concatenate(parts).mean(axis=0)
        axis = centre - light.vector
        axis /= max(np.linalg.norm(axis), 1e-300)
        plane = Plane.from_point_normal(np.zeros(3), axis)
        flat = []
        for p in parts:
            d = p - light.vector
            depth = d @ axis
            if np.any(depth <= 1e-9 * max(np.abs(d).max(), 1.0)):
                return None
            flat.append(plane.to_2d(d / depth[:, None]))
    return np.array([[f.min(axis=0), f.max(axis=0)] for f in flat])


def _overlapping(boxes):
    lo, hi = boxes[:, 0], boxes[:, 1]
    apart = np.any((hi[:, None] < lo[None]) | (hi[None] < lo[:, None]), axis=2)
    np.fill_diagonal(apart, True)
    return not apart.all()


def receiver_pixels(scene, depsgraph, meshes, size):
    """The largest on-screen extent, in pixels, of any of ``meshes``' bounding boxes
    (clipped to the image; a box reaching behind the camera counts as the whole image)."""
    from .core.projection import apply_homogeneous
    width, height = size
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    boxes = scene_read.scene_boxes(scene, depsgraph)
    largest = 0.0
    for obj in meshes:
        clip = apply_homogeneous(matrix, boxes[obj.name])
        if np.any(clip[:, 3] <= 1e-9):
            return float(max(width, height))
        ndc = clip[:, :2] / clip[:, 3:]
        x = np.clip((ndc[:, 0] + 1) / 2 * width, 0, width)
        y = np.clip((ndc[:, 1] + 1) / 2 * height, 0, height)
        largest = max(largest, float(np.ptp(x)), float(np.ptp(y)))
    return largest


def scene_facts(scene, depsgraph, views=1, size=None, target_iou=None):
    """An ``addon.core.auto.SceneFacts`` for the rendered meshes of ``scene`` under its
    chosen light, for ``views`` views at ``size`` pixels (default: the render size) and
    the accuracy ``target_iou`` (default: the scene's AUTO target setting)."""
    from .core.auto import SceneFacts, is_convex
    from .core.silhouette import is_closed
    size = size or scene_read.render_size(scene)
    meshes = scene_read.render_meshes(scene)
    light = scene_read.light_of(scene_read.chosen_light(scene), depsgraph)
    facts = SceneFacts(views=int(views), target_iou=float(target_iou if target_iou is not None
                                                          else scene.umbra.auto_target_iou))
    facts.pixels = int(size[0]) * int(size[1])
    cone = scene_read.spot_cone(scene_read.chosen_light(scene), depsgraph)
    # As addon.masks.shadow_map_pass1 frames it: one view for a sun or a spot narrower
    # than 160 degrees, a cube otherwise.
    facts.cube_map = light.kind != 'SUN' and (cone is None or cone[1] >= np.radians(80.0))
    # Hostile placements (issue 16): a light on or inside a caster, a camera inside one.
    placed = scene_read.placement(scene, depsgraph)
    facts.light_on = placed.light_on_problem(scene_read.chosen_light(scene).name)
    facts.light_inside, facts.camera_inside = bool(placed.light_inside), bool(placed.camera_inside)
    parts, planes, closed, flat = [], [], [], set()
    for obj in meshes:
        vertices, faces, face_edges = scene_read.world_mesh(obj, depsgraph)
        facts.triangles += len(faces)
        used = vertices[np.unique(faces)] if len(faces) else np.zeros((0, 3))
        size_obj = float(np.ptp(used, axis=0).max()) if len(used) else 0.0
        parts.append((vertices, faces, used, face_edges))
        loose, strict = _planar(used, size_obj)
        planes.append(strict)
        if loose is not None:
            flat.add(obj.name)
        closed.append(bool(len(faces)) and is_closed(faces, len(vertices), face_edges))
    facts.planes = sum(p is not None for p in planes)
    # A shadow map is sized from the receivers' size on screen.
    if meshes:
        facts.receiver_pixels = receiver_pixels(scene, depsgraph, meshes, size)
    # The casters: every mesh but the ground the ground-plane method would use, when all
    # the others lie on its lit side.
    ground = None
    # The ground the ground-plane method would take, tested only among the flat meshes.
    chosen = scene_read.chosen_ground(scene, depsgraph, flat)
    i = next((k for k, obj in enumerate(meshes) if obj == chosen), None)
    if i is not None and planes[i] is not None:
        plane = planes[i]
        lit_side = np.sign(plane.normal @ light.vector - (0.0 if light.kind == 'SUN' else plane.offset))
        others = [parts[j][2] for j in range(len(parts)) if j != i and len(parts[j][2])]
        scale = max(float(np.ptp(parts[i][2], axis=0).max()), 1e-30)
        if lit_side != 0 and all(np.all(lit_side * plane.heights(o) >= -1e-7 * scale) for o in others):
            ground = i
    casters = [j for j in range(len(parts)) if j != ground and len(parts[j][1]) and scene_read.casts_shadow(meshes[j])]
    facts.ground_only = ground is not None
    facts.casters = len(casters)
    facts.closed = all(closed[j] or planes[j] is not None for j in casters)
    facts.manifold = all(_edge_manifold(parts[j][1], parts[j][3]) for j in casters)
    if len(casters) <= 1:
        facts.separate = True
    else:
        boxes = _light_boxes([parts[j][2] for j in casters], light)
        facts.separate = boxes is not None and not _overlapping(boxes)
    # Convexity decides only between the ground plane and the rest, so it is tested only
    # where the other two conditions hold, closedness (cheap) first.
    facts.convex = facts.ground_only and facts.separate and bool(casters) \
        and all(planes[j] is not None or closed[j] for j in casters) \
        and all(planes[j] is not None or is_convex(*parts[j][:2]) for j in casters)
    _map_facts(facts, meshes, parts, planes, closed, casters, light)
    return facts


def _smooth_offset(obj):
    """True when Cycles lifts ``obj``'s terminator rays: some face smooth-shaded and the
    object's shadow-terminator geometry offset on."""
    from .masks import _smooth
    return compat.terminator_offset(obj) > 0 and _smooth(obj)


def _thickness(vertices, faces, used, closed):
    """A caster's thickness: three times its volume over its area where closed (a ball's
    radius, half a cube's side), 0 where open (a sheet)."""
    if len(faces) == 0:
        return float("inf")
    if not closed:
        return 0.0
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * float(np.linalg.norm(cross, axis=1).sum())
    volume = abs(float(np.einsum("ij,ij->i", a - used.mean(axis=0), cross).sum())) / 6.0
    return 3.0 * volume / area if area > 0 else 0.0


def _map_facts(facts, meshes, parts, planes, closed, casters, light):
    """What makes a shadow map miss the target: smooth casters that can shadow
    themselves, and the thinnest caster against the scene's extent as the light sees it."""
    from .core.auto import is_convex
    smooth = [j for j in casters if planes[j] is None and _smooth_offset(meshes[j])]
    facts.smooth_casters = len(smooth)
    facts.smooth_self_shadowing = sum(1 for j in smooth if not (closed[j] and is_convex(*parts[j][:2])))
    thick = [_thickness(parts[j][0], parts[j][1], parts[j][2], closed[j]) for j in casters if planes[j] is None]
    facts.thinnest = min(thick, default=float("inf"))
    every = [p[2] for p in parts if len(p[2])]
    if every:
        from .core.geometry import Plane
        points = np.concatenate(every)
        axis = light.vector if light.kind == 'SUN' else points.mean(axis=0) - light.vector
        if np.linalg.norm(axis) > 0:
            flat = Plane.from_point_normal(np.zeros(3), axis).to_2d(points)
            facts.light_extent = float(np.ptp(flat, axis=0).max())
