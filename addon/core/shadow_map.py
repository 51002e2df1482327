"""Two-pass z-buffer shadow maps (lesson section 1.3.3).

Pass 1 renders the scene's depth from the light with Umbra's rasterizer: one
orthographic view fitted to the scene for a sun, one perspective view for a spot, six
(a cube map) for a point light.  Pass 2 takes each visible camera point into the light's
view and compares its depth with the map's: lit when it is not farther than the stored
depth plus the bias.
"""
from dataclasses import dataclass

import numpy as np

from . import jit
from .errors import DegenerateInputError, UmbraError
from .geometry import Light, scene_scale
from .projection import apply_homogeneous
from .raster import depth_map, faces_in_views
from .tolerance import TOL, Tolerance

#: The six cube faces: view axis and up vector (OpenGL's cube-map convention).
CUBE_FACES = (
    ("+X", (1, 0, 0), (0, -1, 0)), ("-X", (-1, 0, 0), (0, -1, 0)),
    ("+Y", (0, 1, 0), (0, 0, 1)), ("-Y", (0, -1, 0), (0, 0, -1)),
    ("+Z", (0, 0, 1), (0, -1, 0)), ("-Z", (0, 0, -1), (0, -1, 0)),
)


@dataclass
class LightView:
    """One view of the light: ``matrix`` ``(4, 4)`` world to clip, ``near``/``far`` the
    clip distances along the view axis, ``texel`` the world size of a texel (at unit
    distance for a perspective view), ``label`` a name for the face."""

    matrix: np.ndarray
    view: np.ndarray
    near: float
    far: float
    ortho: bool
    resolution: int
    texel: float
    label: str = ""


@dataclass
class ShadowMap:
    """Pass 1's result: the views and, per view, the linear depth along the view axis of
    the nearest surface at each texel centre, ``(r, r) float64`` (+inf where empty);
    ``note`` says how the resolution was chosen (empty when it was asked for)."""

    views: list
    depths: list
    note: str = ""


#: Map sizes the resolution rule picks from (a point light's cube faces get half).
MAP_SIZES = (256, 512, 1024, 2048, 4096, 8192)
#: Bytes pass 1 holds per texel while it renders a view (float64 NDC depth, the linear
#: depth it becomes and their temporaries: 16384^2 peaked at 8.7 GB, 32 bytes a texel).
BYTES_PER_TEXEL = 32
#: A map that would take more memory than this is refused, with its estimate, rather
#: than capped: 8192^2 (2 GiB) is honoured, 16384^2 (8 GiB) is not.
MEMORY_BUDGET = 4 * 2 ** 30


class MapTooLargeError(UmbraError):
    """A shadow map whose resolution asks for more memory than MEMORY_BUDGET."""


def texels_per_pixel(target_iou):
    """Texels across per receiver pixel that an accuracy target asks of a shadow map: two
    for IoU 0.99 and above (a texel per pixel along each axis of a light view tilted up to
    60 degrees; the built-in scenes' maps reach 0.99 there), one for 0.97, half below."""
    return 2.0 if target_iou >= 0.99 else (1.0 if target_iou >= 0.97 else 0.5)


def map_resolution(receiver_pixels, target_iou=0.99, sizes=MAP_SIZES):
    """The smallest map size of ``sizes`` with :func:`texels_per_pixel` texels per
    receiver pixel across, for the accuracy target ``target_iou``; the largest of
    ``sizes`` where none is enough (:func:`needed_texels` says by how much)."""
    need = needed_texels(receiver_pixels, target_iou)
    for size in sizes:
        if size >= need:
            return size
    return sizes[-1]


def needed_texels(receiver_pixels, target_iou=0.99):
    """Texels across that ``receiver_pixels`` camera pixels across the map ask for."""
    return texels_per_pixel(target_iou) * max(float(receiver_pixels), 1.0)


def map_bytes(resolution, views=1):
    """Estimated peak bytes of pass 1 for ``views`` views of ``resolution``^2 texels: each
    finished view keeps its float64 depths; the one being rendered holds its temporaries."""
    r2 = float(resolution) ** 2
    return int(8 * r2 * max(views - 1, 0) + BYTES_PER_TEXEL * r2)


def check_memory(resolution, views=1, budget=MEMORY_BUDGET):
    """Raise MapTooLargeError, with the estimate, when the map would take over ``budget``."""
    need = map_bytes(resolution, views)
    if need > budget:
        largest = max((s for s in MAP_SIZES if map_bytes(s, views) <= budget), default=MAP_SIZES[0])
        what = f"{views} x {resolution}^2" if views > 1 else f"{resolution}^2"
        raise MapTooLargeError(
            f"A {what} shadow map needs about {need / 1e9:.1f} GB, over the {budget / 1e9:.1f} GB budget: "
            f"ask for {largest * (2 if views == 6 else 1)} or less, or set Resolution to 0 to size it from the view.")


def receiver_pixels(view, points, pixel_sizes):
    """How many camera pixels across the view's map spans at the receivers the camera
    sees: the mean, over ``points`` ``(k, 3)`` inside the view, of the map's width at
    the point's depth over ``pixel_sizes`` ``(k,)``, the world size of the camera pixel
    there.  ``None`` when no point falls in the view.

    The mean, not the median: a shadow edge costs a pixel about texel / pixel of it, so
    a map whose texels are ``1 / texels_per_pixel`` of the camera's pixels on average over
    what it sees keeps the average loss per edge pixel where the target wants it."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    clip = apply_homogeneous(view.matrix, points)
    w = clip[:, 3]
    ok = w > 0
    ndc = clip[:, :3] / np.where(ok, w, 1.0)[:, None]
    ok &= (np.abs(ndc[:, 0]) <= 1) & (np.abs(ndc[:, 1]) <= 1) & (np.asarray(pixel_sizes) > 0)
    if not ok.any():
        return None
    width = view.texel * view.resolution
    if not view.ortho:
        width = width * -apply_homogeneous(view.view, points[ok])[:, 2]
    return float(np.mean(width / np.asarray(pixel_sizes, dtype=np.float64)[ok]))


#: Where each cube face sits in the cross layout, in tiles (row, column).
_CROSS = {"+Y": (0, 1), "-X": (1, 0), "+Z": (1, 1), "+X": (1, 2), "-Z": (1, 3), "-Y": (2, 1)}


def cross_layout(tiles, views):
    """One image ``(h, w)`` of the views' tiles: a single view as it is, a cube map as a
    cross (+Y on top; -X, +Z, +X, -Z across; -Y below), grey 0.5 between the arms."""
    if len(tiles) == 1:
        return tiles[0]
    r = views[0].resolution
    out = np.full((3 * r, 4 * r), 0.5)
    for view, tile in zip(views, tiles):
        row, col = _CROSS[view.label]
        out[row * r:(row + 1) * r, col * r:(col + 1) * r] = tile
    return out


def _look(eye, forward, up):
    """World-to-eye matrix ``(4, 4)`` looking along ``forward`` (eye space looks down -z)."""
    f = np.asarray(forward, dtype=np.float64)
    f = f / np.linalg.norm(f)
    u = np.asarray(up, dtype=np.float64)
    right = np.cross(f, u)
    if np.linalg.norm(right) < 1e-9:
        right = np.cross(f, [1.0, 0.0, 0.0] if abs(f[0]) < 0.9 else [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -f
    view[:3, 3] = -view[:3, :3] @ np.asarray(eye, dtype=np.float64)
    return view


def _perspective(half_angle, near, far):
    t = 1.0 / np.tan(half_angle)
    return np.array([[t, 0, 0, 0], [0, t, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])


def sun_view(light: Light, points, resolution, margin=0.01):
    """The orthographic view of a sun fitted around ``points`` ``(n, 3)`` (the casters'
    and receivers' bounds as the light sees them)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        raise DegenerateInputError("There is nothing for the shadow map to see.")
    view = _look(points.mean(axis=0) + light.vector, -light.vector, [0.0, 0.0, 1.0])
    eye = apply_homogeneous(view, points)[:, :3]
    size = scene_scale(points)
    lo, hi = eye.min(axis=0) - margin * size, eye.max(axis=0) + margin * size
    # Square texels: the map spans the larger of the two extents.
    half = 0.5 * max(hi[0] - lo[0], hi[1] - lo[1])
    cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
    near, far = -hi[2], -lo[2]
    proj = np.array([[1 / half, 0, 0, -cx / half], [0, 1 / half, 0, -cy / half],
                     [0, 0, -2 / (far - near), -(far + near) / (far - near)], [0, 0, 0, 1]])
    return LightView(proj @ view, view, near, far, True, resolution, 2 * half / resolution, "sun")


def _range(light: Light, points, near_limit):
    dist = np.linalg.norm(np.asarray(points, dtype=np.float64).reshape(-1, 3) - light.vector, axis=1)
    far = 1.05 * float(dist.max(initial=1.0)) + 1e-9
    near = near_limit if near_limit is not None else max(far * 1e-4, 1e-6)
    return near, far


def spot_view(light: Light, direction, half_angle, points, resolution, near=None):
    """The perspective view of a spot light with cone half-angle ``half_angle`` (radians)."""
    n, f = _range(light, points, near)
    half = min(float(half_angle) * 1.02, np.radians(85.0))
    view = _look(light.vector, direction, [0.0, 0.0, 1.0])
    return LightView(_perspective(half, n, f) @ view, view, n, f, False, resolution,
                     2 * np.tan(half) / resolution, "spot")


def cube_views(light: Light, points, resolution, near=None):
    """The six 90-degree views of a point light's cube map."""
    n, f = _range(light, points, near)
    proj = _perspective(np.pi / 4, n, f)
    views = []
    for label, axis, up in CUBE_FACES:
        view = _look(light.vector, axis, up)
        views.append(LightView(proj @ view, view, n, f, False, resolution, 2.0 / resolution, label))
    return views


def render_map(views, vertices, faces, note=""):
    """Pass 1: the depth of ``faces`` ``(m, 3)`` over ``vertices`` ``(n, 3)`` from each view.
    Refuses (MapTooLargeError) a map over the memory budget before any work."""
    if views:
        check_memory(views[0].resolution, len(views))
    faces = np.ascontiguousarray(np.asarray(faces, dtype=np.int64).reshape(-1, 3))
    # A cube map's faces each see a sixth of the scene: one pass over the vertices sorts
    # the faces into the views that may show them, and each view culls only its own.
    own = faces_in_views([v.matrix for v in views], vertices, faces) if len(views) > 1 else [None]
    depths = []
    for v, sub in zip(views, own):
        points, tris = (vertices, faces) if sub is None else _compact(vertices, faces[sub])
        ndc = depth_map(apply_homogeneous(v.matrix, points), tris, v.resolution, v.resolution)
        depths.append(_linear_depth(v, ndc))
    return ShadowMap(list(views), depths, note)


def _compact(vertices, faces):
    """``(vertices, faces)``, or only the vertices ``faces`` use (renumbered) where that is
    a small part of them, so a view that shows little of the scene transforms little."""
    if 4 * faces.size >= len(vertices):
        return vertices, faces
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.reshape(-1)] = True
    keep = np.flatnonzero(used)
    number = np.empty(len(vertices), dtype=np.int64)
    number[keep] = np.arange(len(keep))
    return vertices[keep], number[faces]


def _linear_depth(view, ndc_z):
    """Distance along the view axis of NDC depths ``ndc_z`` (+inf stays +inf), written
    over ``ndc_z`` (pass 1's own buffer): one compiled pass instead of numpy's five
    temporaries of the map's size."""
    out = np.ascontiguousarray(ndc_z, dtype=np.float64)
    jit.set_threads()
    _to_linear(out.reshape(-1), bool(view.ortho), float(view.near), float(view.far))
    return out


@jit.parallel_kernel
def _to_linear(z, ortho, near, far):
    # The same operations in the same order as the numpy expressions this replaced
    # (0.5 (z + 1) (f - n) + n; 2 f n / ((f + n) - z (f - n))), so the same bits.
    span, total, twice = far - near, far + near, 2.0 * far * near
    for i in jit.prange(len(z)):
        if not np.isfinite(z[i]):
            z[i] = np.inf
        elif ortho:
            z[i] = 0.5 * (z[i] + 1.0) * span + near
        else:
            z[i] = twice / (total - z[i] * span)


def lookup(shadow_map: ShadowMap, points, normals, light: Light, *, bias=1.0, slope=2.0, kernel=1,
           tol: Tolerance = TOL):
    """Pass 2: which ``points`` ``(k, 3)`` the light reaches, by the map.

    The bias follows the texel's footprint on the receiver: a point is compared with the
    depth stored at a texel's centre, and its own surface, continued as a plane to the
    ray through that centre, lies deeper or shallower than the point by an amount that
    grows with the texel's world size and with tan(angle to the light).  That amount
    (where the surface comes nearer the light) is what the slope bias scales, so a
    surface the light grazes gets just the bias it needs, uncapped, and no more.

    Parameters
    ----------
    points : (k, 3) float64
        Visible camera points, world space.
    normals : (k, 3) float64
        Their surfaces' normals (any length; zero where unknown), for the slope bias.
    bias : float
        Constant bias, in texels of the map at the point.
    slope : float
        Slope-scaled bias: how many times the receiver plane's own rise towards the light
        between the point and the texel centre read (1 is exactly enough for a plane;
        0 gives acne).
    kernel : int
        Percentage-closer filtering over a ``kernel`` x ``kernel`` block of texels (1: none);
        lit where at least half of the block is.

    Returns
    -------
    (k,) float64
        Fraction of the kernel's texels that find the point lit; points outside every
        view (or beyond its far plane) count as lit, since the map says nothing of them.
    """
    points = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    lit = np.ones(len(points))
    if len(points) == 0:
        return lit
    n = np.ascontiguousarray(np.asarray(normals, dtype=np.float64).reshape(-1, 3))
    n_hat = np.empty_like(n)
    jit.set_threads()
    # Relative to the longest normal: a scene modelled at 1e-6 keeps its normals.
    _unit_rows(n, tol.zero, n_hat)
    face = None if len(shadow_map.views) == 1 else _choose_view(shadow_map.views, points, light)
    half = kernel // 2
    offsets = np.array([(dy, dx) for dy in range(-half, kernel - half) for dx in range(-half, kernel - half)],
                       dtype=np.int64).reshape(-1, 2)
    for i, view in enumerate(shadow_map.views):
        sel = np.arange(len(points)) if face is None else np.flatnonzero(face == i)
        if len(sel) == 0:
            continue
        depths = np.ascontiguousarray(shadow_map.depths[i], dtype=np.float64)
        _lookup_view(np.ascontiguousarray(view.matrix, dtype=np.float64),
                     np.ascontiguousarray(view.view, dtype=np.float64), bool(view.ortho), float(view.near),
                     float(view.far), int(view.resolution), float(view.texel), float(tol.facing), float(bias),
                     float(slope), offsets, depths, points, n_hat, sel, lit)
    return lit


# Pass 2 per point, compiled: numpy's version made about forty temporaries the size of
# the camera's points (2 GB at 2048 x 2048) for a handful of operations a point.  The
# operations and their order are those of the numpy expressions it replaced (the
# transforms as projection.apply_homogeneous sums them), so each point's depth, texel
# and bias come out the same.

@jit.parallel_kernel
def _unit_rows(n, zero, out):
    """Unit rows of ``n`` ``(k, 3)``; zero where a row is shorter than ``zero`` times the
    longest (unknown normals)."""
    k = len(n)
    length = np.empty(k)
    for i in jit.prange(k):
        length[i] = np.sqrt(n[i, 0] * n[i, 0] + n[i, 1] * n[i, 1] + n[i, 2] * n[i, 2])
    longest = 0.0
    for i in range(k):
        longest = max(longest, length[i])
    for i in jit.prange(k):
        known = length[i] > zero * longest
        for c in range(3):
            out[i, c] = n[i, c] / length[i] if known else 0.0


@jit.parallel_kernel
def _lookup_view(matrix, view, ortho, near, far, r, texel0, facing, bias, slope, offsets, depths, points,
                 n_hat, sel, lit):
    """:func:`lookup` of the points ``sel`` in one view, into ``lit``."""
    for j in jit.prange(len(sel)):
        p = sel[j]
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        w = x * matrix[3, 0] + y * matrix[3, 1] + z * matrix[3, 2] + matrix[3, 3]
        if not w > 0:
            lit[p] = 1.0
            continue
        ndc_x = (x * matrix[0, 0] + y * matrix[0, 1] + z * matrix[0, 2] + matrix[0, 3]) / w
        ndc_y = (x * matrix[1, 0] + y * matrix[1, 1] + z * matrix[1, 2] + matrix[1, 3]) / w
        ex = x * view[0, 0] + y * view[0, 1] + z * view[0, 2] + view[0, 3]
        ey = x * view[1, 0] + y * view[1, 1] + z * view[1, 2] + view[1, 3]
        ez = x * view[2, 0] + y * view[2, 1] + z * view[2, 2] + view[2, 3]
        depth = -ez
        if not (abs(ndc_x) <= 1 and abs(ndc_y) <= 1 and depth >= near and depth <= far):
            lit[p] = 1.0
            continue
        col_f = (ndc_x * 0.5 + 0.5) * r
        row_f = (0.5 - ndc_y * 0.5) * r
        col = int(np.rint(col_f - 0.5))
        row = int(np.rint(row_f - 0.5))
        texel = texel0 if ortho else texel0 * depth
        # How the receiver's plane deepens per unit of sideways step (rise_x, rise_y): a
        # step (sx, sy) in the view's x and y (world units at the point's depth) meets the
        # plane rise_x sx + rise_y sy deeper along the ray through the stepped-to texel
        # (first order; exact for an orthographic view).  The denominator is the normal's
        # component along the ray (the cosine to the light): edge-on surfaces (below
        # tol.facing) get that floor, a large, finite rise.  The ray from the light
        # through the point runs along (x/d, y/d, -1).
        nx0, ny0, nz0 = n_hat[p, 0], n_hat[p, 1], n_hat[p, 2]
        nx = nx0 * view[0, 0] + ny0 * view[0, 1] + nz0 * view[0, 2]
        ny = nx0 * view[1, 0] + ny0 * view[1, 1] + nz0 * view[1, 2]
        nz = nx0 * view[2, 0] + ny0 * view[2, 1] + nz0 * view[2, 2]
        if ortho:
            den, ray = nz, 1.0
        else:
            d = max(-ez, 1e-300)
            den = nz - (nx * ex + ny * ey) / d
            ray = np.sqrt(1.0 + (ex * ex + ey * ey) / (d * d))
        floor = facing * ray
        if abs(den) < floor:
            den = -floor if den < 0 else floor
        scale = 0.0 if (nx == 0 and ny == 0 and nz == 0) else 1.0 / den
        rise_x, rise_y = nx * scale, ny * scale
        hits = 0.0
        for o in range(len(offsets)):
            rr = min(max(row + offsets[o, 0], 0), r - 1)
            cc = min(max(col + offsets[o, 1], 0), r - 1)
            # The texel centre's offset from the point, in world units at the point.
            step_x = (cc + 0.5 - col_f) * texel
            step_y = (row_f - (rr + 0.5)) * texel
            towards = max(-(rise_x * step_x + rise_y * step_y), 0.0)
            allowed = depth - texel * bias - slope * towards
            if allowed <= depths[rr, cc]:
                hits += 1.0
        lit[p] = hits / len(offsets)


def _choose_view(views, points, light):
    """Index of the view each point falls in: the cube face of its major axis, else 0."""
    if len(views) == 1:
        return np.zeros(len(points), dtype=np.int64)
    d = points - light.vector
    axis = np.argmax(np.abs(d), axis=1)
    sign = np.take_along_axis(d, axis[:, None], axis=1)[:, 0] < 0
    return axis * 2 + sign.astype(np.int64)
