"""Automatic method choice: the cheapest of Umbra's methods that is exact for a scene,
from a few facts about it, with the reason in one line.

Exact here means: the method's assumptions hold for the scene, so its mask agrees with
the reference up to pixel sampling.

1. One planar receiver, every other mesh on its lit side, each of them convex and none
   able to shadow another: nothing is shadowed but the ground, so the ground-plane
   shadows are the whole answer, at the cost of one outline per caster.
2. Otherwise, of the exact methods that hold for the casters (shadow volumes when every
   caster edge joins at most two faces; the scan-line method and the polygon database
   for any polygons), the one whose estimated seconds for the scene's views are fewest:
   the database pays its cut once, the others pay per view (COSTS, measured by the
   atlas on two cores at 256 x 256).
3. A scene too large for any of them: a shadow map, at the resolution the receivers'
   size on screen and the accuracy target ask for, and no larger.
"""
from dataclasses import dataclass, field

import numpy as np

from .errors import CameraPlacementError, LightPlacementError
from .tolerance import TOL

#: Above this many triangles the database's build (about 7 s per 50k on two cores)
#: is not considered.
DATABASE_LIMIT = 60_000
#: Above this many triangles a shadow map's two passes cost less than the volumes'.
VOLUME_LIMIT = 500_000
#: ... and than the scan-line method's rows.
SCANLINE_LIMIT = 200_000
#: Seconds as (fixed, per triangle), from the atlas's growth runs (two cores, 256 x 256):
#: per view for the volumes, the scan-line method and a view of the database; once for
#: the database's cut, whose shadows merge into outlines only for closed casters (open
#: ones cut about ten times slower).
COSTS = {"shadow_volume": (0.015, 1.2e-6), "scanline": (0.03, 2e-5), "polygon_db_view": (0.003, 5e-7),
         "polygon_db_build": (0.02, 1.5e-4)}
OPEN_CUT_FACTOR = 10.0
#: Shadow-map resolutions AUTO picks from.
MAP_SIZES = (256, 512, 1024, 2048, 4096)


@dataclass
class SceneFacts:
    """What the choice needs to know about a scene.

    ``planes``: how many meshes are flat; ``casters``: how many meshes may cast a
    shadow (all but a ground with everything on its lit side); ``ground_only``: one of them is a ground with
    every other mesh wholly on its lit side; ``convex``: every mesh but that ground is
    closed and convex (only examined where ``ground_only`` and ``separate`` hold, the one
    case it decides; False elsewhere); ``separate``: no caster's shadow can reach another caster (their
    bounds as the light sees them do not overlap); ``closed``: every caster is closed
    (or flat); ``manifold``: no caster edge joins more than two faces;
    ``views``: how many views will be rendered; ``triangles``: in the scene;
    ``receiver_pixels``: the largest on-screen extent, in pixels, of a receiver (read
    from a scene only past SCANLINE_LIMIT triangles, where a map can be chosen);
    ``target_iou``: the accuracy the scene asks for (a shadow map is sized for it; the
    exact methods meet any target).
    """

    planes: int = 0
    casters: int = 1
    ground_only: bool = False
    convex: bool = False
    separate: bool = False
    closed: bool = False
    manifold: bool = False
    views: int = 1
    triangles: int = 0
    receiver_pixels: float = 512.0
    target_iou: float = 0.99
    notes: list = field(default_factory=list)
    #: Hostile placements (issue 16), from ``addon.scene_read.placement``: the refusal
    #: when the light lies on a caster's surface (every method refuses it), and whether
    #: the light or the camera is inside a closed mesh.
    light_on: str = ""
    light_inside: bool = False
    camera_inside: bool = False


@dataclass
class Choice:
    """``method`` (a compare method name), ``params`` for it, and ``why`` in one line."""

    method: str
    why: str
    params: dict = field(default_factory=dict)


def texels_per_pixel(target_iou):
    """Texels across per receiver pixel that an accuracy target asks of a shadow map: two
    for IoU 0.99 and above (a texel per pixel along each axis of a light view tilted up to
    60 degrees; the built-in scenes' maps reach 0.99 there), one for 0.97, half below."""
    return 2.0 if target_iou >= 0.99 else (1.0 if target_iou >= 0.97 else 0.5)


def map_resolution(receiver_pixels, target_iou=0.99):
    """The smallest map size of MAP_SIZES with :func:`texels_per_pixel` texels per
    receiver pixel across, for the accuracy target ``target_iou``."""
    need = texels_per_pixel(target_iou) * max(float(receiver_pixels), 1.0)
    for size in MAP_SIZES:
        if size >= need:
            return size
    return MAP_SIZES[-1]


def choose_method(facts: SceneFacts) -> Choice:
    """The :class:`Choice` for a scene described by ``facts``."""
    # Hostile placements (issue 16), apart from the cost model: never a method that would
    # refuse the scene or be wrong in it.
    if facts.light_on:
        raise LightPlacementError(facts.light_on)
    if facts.light_inside or facts.camera_inside:
        return _placed_choice(facts)
    if facts.casters == 0:
        return Choice("shadow_volume", "nothing but the ground: no shadow to draw, so the cheapest count "
                                       "(shadow volumes, none of them needed)")
    if facts.ground_only and facts.convex and facts.separate:
        return Choice("ground_plane", "one planar receiver with every caster above it, each convex and none "
                                      "shadowing another: ground-plane shadows are exact")
    t, views = facts.triangles, max(1, facts.views)

    def per_view(method):
        fixed, per = COSTS[method]
        return views * (fixed + per * t)

    options = {}
    if facts.manifold and t <= VOLUME_LIMIT:
        options["shadow_volume"] = per_view("shadow_volume")
    if t <= SCANLINE_LIMIT:
        options["scanline"] = per_view("scanline")
    if t <= DATABASE_LIMIT:
        fixed, per = COSTS["polygon_db_build"]
        cut = fixed + per * t * (1.0 if facts.closed else OPEN_CUT_FACTOR)
        options["polygon_db"] = cut + per_view("polygon_db_view")
    if options:
        method = min(options, key=options.get)
        rivals = ", ".join(f"{m} {s:.2g} s" for m, s in sorted(options.items(), key=lambda kv: kv[1]))
        why = {"shadow_volume": "every caster is closed: shadow volumes count exactly" if facts.closed else
               "every caster edge joins at most two faces: shadow volumes count exactly, open borders as "
               "silhouettes",
               "scanline": "casters that volumes cannot count (an edge of three faces or more): the scan-line "
               "method cuts every span exactly",
               "polygon_db": f"one light and {views} views: the polygon database is cut once and rasterized "
               "per view"}[method]
        return Choice(method, f"{why} (estimated for {views} view(s) of {t} triangles: {rivals})")
    size = map_resolution(facts.receiver_pixels, facts.target_iou)
    return Choice("shadow_map", f"{t} triangles, too many to count exactly in time: a shadow map of {size}^2, {texels_per_pixel(facts.target_iou):g} "
                                f"texels per pixel across the largest receiver ({facts.receiver_pixels:.0f} px on "
                                f"screen) for IoU {facts.target_iou:g}", {"resolution": size})


def _placed_choice(facts):
    """AUTO's choice with the light or the camera inside a closed mesh: shadow volumes
    (which turn a caster round a light inside out, and count z-fail round a camera
    inside), else the scan-line method or a shadow map for a light inside (exact there),
    the polygon database for a camera inside; an error when none of them holds."""
    where = "the light is inside a closed caster" if facts.light_inside else "the camera is inside a closed mesh"
    t = facts.triangles
    if facts.manifold and t <= VOLUME_LIMIT:
        return Choice("shadow_volume", f"{where}: shadow volumes count it exactly (ground-plane shadows "
                                       "cannot show it)")
    if facts.camera_inside:
        if t <= DATABASE_LIMIT:
            return Choice("polygon_db", f"{where}: the polygon database draws it exactly")
        raise CameraPlacementError("The camera is inside a closed mesh, and the scene is too large for the shadow "
                                  "volumes or the polygon database, the methods that draw from there: move the "
                                  "camera out")
    if t <= SCANLINE_LIMIT:
        return Choice("scanline", f"{where}: the scan-line method cuts every span exactly")
    size = map_resolution(facts.receiver_pixels, facts.target_iou)
    return Choice("shadow_map", f"{where} and {t} triangles: a shadow map of {size}^2", {"resolution": size})


def is_convex(vertices, faces, tol_scale=None, chunk=4_000_000, exhaustive=200_000):
    """True when the closed triangle mesh ``faces`` ``(m, 3)`` of ``vertices`` ``(n, 3)``
    lies wholly behind each of its faces' planes (within ``tol_scale`` of its size; by
    default the tolerance's ``planar``, since a flat quad split in two, stored in
    float32, bends by about that much).

    Up to ``exhaustive`` point-plane tests, every vertex against every face.  Past that,
    every edge must be convex (the far corner of each face behind its neighbour's plane)
    and every vertex behind the planes of an even sample of 64 faces: a closed, connected,
    consistently oriented surface that is convex at every edge is a convex body's surface,
    unless it winds round more than once, which the sampled planes catch."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) < 4:
        return False
    used_ids = np.unique(faces)
    used = vertices[used_ids]
    size = float(np.ptp(used, axis=0).max()) or 1.0
    a = vertices[faces[:, 0]]
    n = np.cross(vertices[faces[:, 1]] - a, vertices[faces[:, 2]] - a)
    length = np.linalg.norm(n, axis=1)
    good = length > 1e-300
    unit = np.where(good[:, None], n / np.where(good, length, 1.0)[:, None], 0.0)
    offset = np.einsum("ij,ij->i", unit, a)
    eps = (TOL.planar if tol_scale is None else tol_scale) * size
    if len(used) * len(faces) > exhaustive:
        # Each directed edge (u, v) of a face meets (v, u) of its neighbour.
        u, v = faces[:, [0, 1, 2]].reshape(-1), faces[:, [1, 2, 0]].reshape(-1)
        far = faces[:, [2, 0, 1]].reshape(-1)
        face_of = np.repeat(np.arange(len(faces)), 3)
        key, twin = u * len(vertices) + v, v * len(vertices) + u
        order = np.argsort(key)
        at = np.searchsorted(key[order], twin)
        at = np.minimum(at, len(key) - 1)
        found = key[order][at] == twin
        if not found.all():
            return False
        other = order[at]
        heights = np.einsum("ij,ij->i", unit[face_of[other]], vertices[far]) - offset[face_of[other]]
        if heights.max() > eps:
            return False
        sample = np.linspace(0, len(faces) - 1, min(64, len(faces))).astype(np.int64)
        return bool((used @ unit[sample].T - offset[sample]).max() <= eps)
    step = max(1, chunk // max(len(used), 1))
    for lo in range(0, len(faces), step):
        heights = used @ unit[lo:lo + step].T - offset[lo:lo + step]
        if heights.max() > eps:
            return False
    return True
