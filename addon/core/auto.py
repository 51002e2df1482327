"""Automatic method choice: the fastest of Umbra's methods that reaches the scene's
accuracy target, from a few facts about it, with the reason in one line.

Exact here means: the method's assumptions hold for the scene, so its mask agrees with
the reference up to pixel sampling.

1. One planar receiver, every other mesh on its lit side, each of them convex and none
   able to shadow another: nothing is shadowed but the ground, so the ground-plane
   shadows are the whole answer, at the cost of one outline per caster.
2. Otherwise every method that can reach the target is weighed by its estimated
   seconds for the scene's views and pixels (one cost function per method, fitted to
   ``python -m pipeline bench --scans`` and counted in probes of this machine's speed at
   the moment, addon.core.machine_speed), and the fewest seconds win:

   - shadow volumes when every caster edge joins at most two faces, the scan-line
     method and the polygon database for any polygons: exact, self-shadows of smooth
     casters included (their terminator rays go to addon.core.ray_query, uncapped);
   - a shadow map, at the resolution :func:`map_resolution` gives, only where nothing
     in the scene makes a map inexact (:func:`map_trouble`): a smooth caster (the map's
     bias cannot follow Cycles' lifted terminator rays: a band of wrong pixels along
     every terminator, wide where the caster shadows itself, 0.97 to 0.985 IoU on the
     scans at 2048), or a caster thinner than two texels (an open sheet among them).
3. A scene too large for every exact method: a shadow map anyway, the why saying so.
"""
from dataclasses import dataclass, field, replace

import numpy as np

from . import shadow_map
from .errors import CameraPlacementError, LightPlacementError
from .tolerance import TOL

#: Above this many triangles the database's build (minutes) is not considered.
DATABASE_LIMIT = 60_000
#: Above this many triangles a shadow map's two passes cost less than the volumes'.
VOLUME_LIMIT = 500_000
#: ... and than the scan-line method's rows.
SCANLINE_LIMIT = 200_000
#: The cost constants below are counted in probes (addon.core.machine_speed): seconds of
#: the probe's fixed workload on the machine at the moment of the choice, so that one fit
#: holds on an idle machine and on a loaded one alike.  An estimate in seconds is the cost
#: in probes times :func:`probe_seconds`.  Fitted to ``python -m pipeline bench --scans``,
#: whose ``est/ours`` column and per-method refit line say how far each has drifted.
#:
#: The volumes and the scan-line method: their build once (the volume meshes; the
#: light-centred preprocessing) as (fixed, per triangle), then each view's mask as
#: (fixed, per triangle, per pixel).  The volumes' were refitted when their build got
#: about three times quicker (compiled passes, edges written from the build): build and
#: mask fitted apart, by relative least squares, to one ``bench --scans --methods
#: shadow_volume`` run of all six scans at 256 and 512 px under load (load average 6 to
#: 9, probes of 23 to 46 ms): est/ours 0.72 to 1.10 on those rows.
VOLUME_BUILD_COST = (0.95, 8.1e-5)
VOLUME_VIEW_COST = (1.27, 5.1e-5, 1.6e-5)
#: The scan-line method's were refitted the same way when its preprocessing became a
#: light-space index and its rows were compiled (issue 17): est/ours 0.49 to 1.18 on an
#: all-method ``bench --scans --sizes 256,512 --repeats 1`` run, probes of 7 to 15 ms.
SCANLINE_BUILD_COST = (0.48, 6.9e-5)
SCANLINE_VIEW_COST = (2.6, 2.66e-4, 2.76e-5)
#: A shadow map's two passes: (fixed, per triangle, per map texel, per texel squared,
#: per pixel).  A texel costs more in a larger map (a 4096^2 map, 134 MB of depths, about
#: 110 probes; a 2048^2 one about 11): the square term.
#: Divided by 2.85, the median est/ours of the same run, when both passes were compiled
#: (issue 17): est/ours 0.52 to 1.61 after.
MAP_COST = (2.45, 3.5e-6, 4.1e-7, 1.11e-13, 2.1e-5)
#: Ground-plane shadows: (fixed, per triangle of the scene, per pixel).
GROUND_COST = (3.49, 4.78e-4, 1.62e-6)
#: The polygon database: its cut once as (fixed, per triangle), then a view as (fixed,
#: per triangle); open casters cost OPEN_CUT_FACTOR times more.  Refitted after the
#: batched 2-chain merge (issue 14) to ``bench --scans arcade_sun,spot_wall,suzanne_tilted,
#: stone_point --sizes 256 --methods polygon_db`` on an idle machine: 81, 108, 580 and 186
#: probes at 850, 5.9k, 15.7k (open) and 20k triangles.  To refit again, divide
#: DATABASE_COST and DATABASE_VIEW_COST by the median est/ours that bench prints for it;
#: refit the two numbers of DATABASE_COST apart only if that ratio grows or shrinks with
#: the triangles.
DATABASE_COST = (70.0, 5.0e-3)
DATABASE_VIEW_COST = (5.0, 3.0e-4)
OPEN_CUT_FACTOR = 4.0
#: A caster thinner than this many map texels can slip between them.
THIN_TEXELS = 2.0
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
    exact methods meet any target); ``pixels``: of one view; ``smooth_casters``: how many
    casters are smooth-shaded with Cycles' terminator offset on (each has a terminator
    band where Cycles lifts its shadow rays); ``smooth_self_shadowing``: how many of those
    are not convex, so shadow themselves along it; ``thinnest``: the world size of the
    thinnest caster (three times its volume over its area where closed, 0 for an open
    sheet); ``light_extent``: the world size of the scene across the light's view, which
    a map's texels divide.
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
    pixels: int = 256 * 256
    smooth_casters: int = 0
    smooth_self_shadowing: int = 0
    thinnest: float = float("inf")
    light_extent: float = 0.0
    #: Whether a shadow map of the light is a cube of six faces (a point light, a spot
    #: wider than 160 degrees), each of half the resolution: 1.5 times the texels.
    cube_map: bool = False
    #: Seconds of the speed probe (addon.core.machine_speed) the estimates are counted
    #: in; 0 times it when first needed.
    probe_seconds: float = 0.0
    notes: list = field(default_factory=list)
    #: Hostile placements (issue 16), from ``addon.scene_read.placement``: the refusal
    #: when the light lies on a caster's surface (every method refuses it), and whether
    #: the light or the camera is inside a closed mesh.
    light_on: str = ""
    light_inside: bool = False
    camera_inside: bool = False


@dataclass
class Choice:
    """``method`` (a compare method name), ``params`` for it, ``why`` in one line, and the
    ``estimates`` (seconds) of every method weighed."""

    method: str
    why: str
    params: dict = field(default_factory=dict)
    #: Estimated seconds of each method weighed.
    estimates: dict = field(default_factory=dict)


def texels_per_pixel(target_iou):
    """The shadow map's rule (addon.core.shadow_map.texels_per_pixel)."""
    return shadow_map.texels_per_pixel(target_iou)


def map_resolution(receiver_pixels, target_iou=0.99):
    """The shadow map's resolution rule (addon.core.shadow_map.map_resolution) over
    AUTO's MAP_SIZES."""
    return shadow_map.map_resolution(receiver_pixels, target_iou, MAP_SIZES)


def facts_map_resolution(facts):
    """The map size AUTO weighs and picks for ``facts``: the one call of
    :func:`map_resolution`."""
    return map_resolution(facts.receiver_pixels, facts.target_iou)


def probe_seconds(facts):
    """The unit of every estimate: ``facts.probe_seconds``, or the probe timed now."""
    if facts.probe_seconds > 0:
        return facts.probe_seconds
    from .machine_speed import probe_seconds as timed
    return timed()


def _built_once(facts, build, view):
    """Probes of a method built once (``build``: fixed, per triangle) and drawn per view
    (``view``: fixed, per triangle, per pixel)."""
    t = facts.triangles
    return build[0] + build[1] * t + max(1, facts.views) * (view[0] + view[1] * t + view[2] * facts.pixels)


def volume_seconds(facts):
    """Estimated seconds of the shadow volumes (their build once, every view's mask)."""
    return probe_seconds(facts) * _built_once(facts, VOLUME_BUILD_COST, VOLUME_VIEW_COST)


def scanline_seconds(facts):
    """Estimated seconds of the scan-line method (its preprocessing once, every view's
    rows)."""
    return probe_seconds(facts) * _built_once(facts, SCANLINE_BUILD_COST, SCANLINE_VIEW_COST)


def map_texels(facts, resolution):
    """Texels of a shadow map of ``resolution``: its square, or six faces of half the
    resolution (at least 256) for a cube map."""
    if facts.cube_map:
        return 6 * max(256, int(resolution) // 2) ** 2
    return int(resolution) ** 2


def map_seconds(facts, resolution):
    """Estimated seconds of a shadow map of ``resolution`` (its two passes)."""
    fixed, per_triangle, per_texel, per_texel_squared, per_pixel = MAP_COST
    texels = map_texels(facts, resolution)
    return probe_seconds(facts) * (fixed + per_triangle * facts.triangles + per_texel * texels
                                   + per_texel_squared * texels ** 2 + max(1, facts.views) * per_pixel * facts.pixels)


def ground_seconds(facts):
    """Estimated seconds of ground-plane shadows (the outlines, then every view's mask)."""
    fixed, per_triangle, per_pixel = GROUND_COST
    return probe_seconds(facts) * (fixed + per_triangle * facts.triangles + max(1, facts.views) * per_pixel
                                   * facts.pixels)


def database_seconds(facts):
    """Estimated seconds of the polygon database: its cut once (OPEN_CUT_FACTOR times
    slower for open casters), then a raster of its fragments per view.  The one place to
    refit when the database changes (see DATABASE_COST)."""
    fixed, per_triangle = DATABASE_COST
    t = facts.triangles
    factor = 1.0 if facts.closed else OPEN_CUT_FACTOR
    cut = (fixed + per_triangle * t) * factor
    view_fixed, per_fragment = DATABASE_VIEW_COST
    return probe_seconds(facts) * (cut + max(1, facts.views) * (view_fixed + per_fragment * t * factor))


def method_seconds(method, facts, resolution=None):
    """Estimated seconds of ``method`` (a compare method name) on ``facts``; a shadow
    map at ``resolution`` (default: the one AUTO would pick).  None for a method with no
    cost function."""
    costs = {"shadow_volume": volume_seconds, "scanline": scanline_seconds, "polygon_db": database_seconds,
             "ground_plane": ground_seconds}
    if method == "shadow_map":
        return map_seconds(facts, resolution or facts_map_resolution(facts))
    return costs[method](facts) if method in costs else None


def map_trouble(facts, resolution):
    """Why a shadow map of ``resolution`` would miss the target here ('' when nothing
    does): smooth casters (whose terminator bands a map's bias cannot follow, the more
    so where they shadow themselves), or casters thinner than two of its texels."""
    if facts.smooth_self_shadowing:
        return (f"{facts.smooth_self_shadowing} smooth caster(s) shadow themselves: a map's bias leaves a band "
                "of wrong pixels along each terminator, where Cycles lifts its shadow rays")
    if facts.smooth_casters:
        return (f"{facts.smooth_casters} smooth caster(s): a map's bias cannot follow Cycles' lifted rays along "
                "their terminator bands")
    texel = facts.light_extent / max(resolution, 1)
    if facts.thinnest < THIN_TEXELS * texel or facts.thinnest <= 0:
        return (f"a caster {facts.thinnest:.3g} thick (an open sheet counts as 0), under {THIN_TEXELS:g} "
                f"texels of {texel:.3g} at {resolution}^2: it slips between them")
    return ""


def estimates(facts):
    """``(options, excluded)``: estimated seconds of each method that can reach the
    target on ``facts``, and why each other one is left out."""
    t = facts.triangles
    options, excluded = {}, {}
    if not facts.manifold:
        excluded["shadow_volume"] = "an edge joins three faces or more"
    elif t > VOLUME_LIMIT:
        excluded["shadow_volume"] = f"over {VOLUME_LIMIT} triangles"
    else:
        options["shadow_volume"] = volume_seconds(facts)
    if t <= SCANLINE_LIMIT:
        options["scanline"] = scanline_seconds(facts)
    else:
        excluded["scanline"] = f"over {SCANLINE_LIMIT} triangles"
    if t <= DATABASE_LIMIT:
        options["polygon_db"] = database_seconds(facts)
    else:
        excluded["polygon_db"] = f"over {DATABASE_LIMIT} triangles"
    size = facts_map_resolution(facts)
    trouble = map_trouble(facts, size)
    if trouble:
        excluded["shadow_map"] = trouble
    else:
        options["shadow_map"] = map_seconds(facts, size)
    return options, excluded


def choose_method(facts: SceneFacts) -> Choice:
    """The :class:`Choice` for a scene described by ``facts``; its ``estimates`` hold the
    seconds estimated for every method weighed."""
    # Hostile placements (issue 16), apart from the cost model: never a method that would
    # refuse the scene or be wrong in it.
    if facts.light_on:
        raise LightPlacementError(facts.light_on)
    # One probe for every estimate of the choice.
    facts = replace(facts, probe_seconds=probe_seconds(facts))
    if facts.light_inside or facts.camera_inside:
        return _placed_choice(facts)
    if facts.casters == 0:
        return Choice("shadow_volume", "nothing but the ground: no shadow to draw, so the cheapest count "
                                       "(shadow volumes, none of them needed)")
    if facts.ground_only and facts.convex and facts.separate:
        return Choice("ground_plane", "one planar receiver with every caster above it, each convex and none "
                                      "shadowing another: ground-plane shadows are exact", {},
                      {"ground_plane": ground_seconds(facts)})
    t, views = facts.triangles, max(1, facts.views)
    options, excluded = estimates(facts)
    size = facts_map_resolution(facts)
    exact = {m: s for m, s in options.items() if m != "shadow_map"}
    if not exact:
        # Too large for every exact method: the map, whatever it may miss.
        seconds = map_seconds(facts, size)
        caveat = f"; it may miss the target: {excluded['shadow_map']}" if "shadow_map" in excluded else ""
        return Choice("shadow_map", f"{t} triangles, too many to count exactly in time: a shadow map of {size}^2, "
                                    f"{texels_per_pixel(facts.target_iou):g} texels per pixel across the largest "
                                    f"receiver ({facts.receiver_pixels:.0f} px on screen) for IoU "
                                    f"{facts.target_iou:g}{caveat}", {"resolution": size},
                      {"shadow_map": seconds})
    method = min(options, key=options.get)
    rivals = ", ".join(f"{m} {s:.2g} s" for m, s in sorted(options.items(), key=lambda kv: kv[1]))
    left_out = "; ".join(f"not {m}: {why}" for m, why in excluded.items())
    why = {"shadow_volume": "every caster is closed: shadow volumes count exactly" if facts.closed else
           "every caster edge joins at most two faces: shadow volumes count exactly, open borders as "
           "silhouettes",
           "scanline": "the scan-line method cuts every span exactly" + (
               "" if facts.manifold else " (an edge of three faces or more, which volumes cannot count)"),
           "polygon_db": f"one light and {views} views: the polygon database is cut once and rasterized "
           "per view",
           "shadow_map": f"nothing here makes a map miss IoU {facts.target_iou:g} (no smooth caster, none "
           f"thinner than {THIN_TEXELS:g} texels): a shadow map of {size}^2 is fastest"}[method]
    params = {"resolution": size} if method == "shadow_map" else {}
    return Choice(method, f"{why} (estimated for {views} view(s) of {t} triangles at {facts.pixels} px, on this "
                          f"machine now (speed probe {1000 * facts.probe_seconds:.3g} ms): {rivals}"
                          f"{'; ' + left_out if left_out else ''})", params, dict(options))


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
