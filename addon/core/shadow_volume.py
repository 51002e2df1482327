"""Shadow volumes (lesson section 1.3.2): the region a caster hides from the light, as a
closed, outward-facing mesh, and the +1/-1 count that tells which camera pixels lie in it.
"""
from dataclasses import dataclass

import numpy as np

from .errors import DegenerateInputError
from .geometry import Light, check_mesh, scene_scale
from .raster import fragment_batches
from .silhouette import boundary_edges, facing_sign, is_closed
from .tolerance import TOL, Tolerance


@dataclass
class ShadowVolume:
    """A shadow volume.

    ``vertices`` ``(k, 4) float64`` homogeneous points (w = 0 for points at infinity);
    ``faces`` ``(f, 3) int64``, every face's normal pointing out of the volume: first the
    near cap (``n_cap`` faces, the caster's faces turned to the light), then the far cap
    (as many), then the sides.  ``path`` is ``'silhouette'`` for a closed caster (its
    light-facing faces and their silhouette) or ``'open'`` (an open or non-manifold caster:
    both sides of every face block light, and border edges are silhouettes of their own).
    """

    vertices: np.ndarray
    faces: np.ndarray
    n_cap: int
    path: str
    silhouette_edges: int

    @property
    def empty(self):
        return len(self.faces) == 0

    def finite_vertices(self, reach):
        """Cartesian points ``(k, 3)``, points at infinity placed ``reach`` along their direction."""
        v = self.vertices
        w = v[:, 3:4]
        safe = np.where(w > 0, w, 1.0)
        return np.where(w > 0, v[:, :3] / safe, v[:, :3] * reach)


def scene_reach(light: Light, points, caster=None):
    """A distance from the light (or, for a sun, along it) past every one of ``points``
    ``(n, 3)``.  With the ``caster``'s vertices ``(k, 3)``, a sun's reach is only as long
    as that caster needs: from its nearest vertex along the light to the farthest of
    ``points``, so its volume's sides stop where the scene does rather than a scene's
    width beyond (less to rasterize, the same count)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    size = scene_scale(points)
    if light.kind == "SUN":
        if caster is not None and len(points) and len(caster):
            along = -light.vector
            need = float((points @ along).max() - (np.asarray(caster, dtype=np.float64) @ along).min())
            return max(need, 0.0) + 0.01 * size + 1e-9
        return 1.1 * size + 1e-9
    return 1.1 * float(np.linalg.norm(points - light.vector, axis=1).max(initial=0.0)) + 0.1 * size + 1e-9


def shadow_volume(vertices, faces, light: Light, *, reach, infinite=False, face_edges=None,
                  tol: Tolerance = TOL):
    """Build the shadow volume of one caster.

    Parameters
    ----------
    vertices : (n, 3) float64
        The caster's vertices, world space.
    faces : (m, 3) int64
    light : Light
    reach : float
        How far the volume extends: for a point light, the distance from the light of
        its far cap; for a sun, the length of the extrusion.  :func:`scene_reach` gives
        one that covers a scene.
    infinite : bool
        Extrude to infinity in homogeneous coordinates instead (w = 0).
    face_edges : (m, 3) int64, optional
        Edge ids of the faces' sides (see :func:`addon.core.silhouette.boundary_edges`).

    Returns
    -------
    ShadowVolume
        Closed (every edge met once in each direction), with finite coordinates.
    """
    vertices, faces = check_mesh(vertices, faces, "caster")
    scale = scene_scale(vertices)
    if not np.isfinite(reach) or reach <= 0:
        raise DegenerateInputError("The shadow volume's reach must be a positive distance.")
    keep = np.ones(len(faces), dtype=bool)
    if light.kind == "POINT":
        # Faces that touch the light itself have no direction to be extruded along.
        at_light = np.linalg.norm(vertices - light.vector, axis=1) <= tol.clip * scale
        keep &= ~np.any(at_light[faces], axis=1)
    facing = facing_sign(vertices, faces, light, tol)
    facing[~keep] = 0
    closed = bool(keep.all()) and is_closed(faces, len(vertices), face_edges)
    front, back = facing > 0, facing < 0
    caps = faces[front]
    cap_edges = None if face_edges is None else face_edges[front]
    if not closed:
        caps = np.concatenate([caps, faces[back][:, ::-1]])
        if cap_edges is not None:
            cap_edges = np.concatenate([cap_edges, face_edges[back][:, [1, 0, 2]]])
    path = "silhouette" if closed else "open"
    if len(caps) == 0:
        return ShadowVolume(np.zeros((0, 4)), np.zeros((0, 3), np.int64), 0, path, 0)

    rim = boundary_edges(caps, len(vertices), cap_edges)
    used = np.zeros(len(vertices), dtype=bool)
    used[caps.reshape(-1)] = True
    index = np.cumsum(used) - 1
    near = vertices[used]
    far = _extrude(near, light, reach, infinite)
    k = len(near)
    homogeneous = np.concatenate([np.column_stack([near, np.ones(k)]), far])
    caps = index[caps]
    a, b = index[rim[:, 0]], index[rim[:, 1]]
    # The near cap faces the light as the caster's faces do; the far cap is turned round;
    # the side on edge a->b is the quad (b, a, a', b'), whose normal points away from the
    # cap's interior.
    out = np.concatenate([
        caps,
        caps[:, ::-1] + k,
        np.column_stack([b, a, a + k]),
        np.column_stack([b, a + k, b + k]),
    ])
    return ShadowVolume(homogeneous, out.astype(np.int64), len(caps), path, len(rim))


def shadows_nothing(vertices, light: Light, others, tol: Tolerance = TOL):
    """True when a flat caster's volume can hold no point of the scene but its own.

    A flat caster (a ground, a wall) shadows only what lies on the far side of its plane
    from the light.  When every one of ``others`` ``(k, 3)`` (the other objects' bounding
    boxes) is on the light's side, its volume would be modelled for nothing.

    Parameters
    ----------
    vertices : (n, 3) float64
    light : Light
    others : (k, 3) float64
    """
    from .geometry import flat_plane
    plane = flat_plane(vertices, tol)
    if plane is None:
        return False
    size = scene_scale(np.vstack([vertices, others])) if len(others) else scene_scale(vertices)
    if light.kind == "SUN":
        side = float(plane.normal @ light.vector)
    else:
        side = float(plane.heights(light.vector[None])[0])
    if abs(side) <= tol.clip * size:
        return False
    heights = plane.heights(others) * np.sign(side) if len(others) else np.zeros(0)
    return bool(np.all(heights >= -tol.planar * size))


def _extrude(points, light, reach, infinite):
    if light.kind == "SUN":
        away = np.broadcast_to(-light.vector, points.shape)
        if infinite:
            return np.column_stack([away, np.zeros(len(points))])
        return np.column_stack([points + away * reach, np.ones(len(points))])
    direction = points - light.vector
    if infinite:
        return np.column_stack([direction, np.zeros(len(points))])
    dist = np.linalg.norm(direction, axis=1, keepdims=True)
    # Every far point is ``reach`` from the light, or a little past its near point.
    scale = np.maximum(reach, dist * 1.01) / np.maximum(dist, 1e-300)
    return np.column_stack([light.vector + direction * scale, np.ones(len(points))])


def needs_zfail(volume: ShadowVolume, camera_matrix, tol: Tolerance = TOL):
    """True when z-pass could miscount: some of the volume lies at or behind the camera's
    near plane (the camera may be inside it, or the near plane cuts it).

    If every vertex is in front of the near plane, so is the whole volume (it lies in the
    convex hull of its vertices), the eye is outside it and z-pass sees every entry.
    """
    clip = volume.vertices @ np.asarray(camera_matrix, dtype=np.float64).T
    return bool(np.any(clip[:, 2] + clip[:, 3] <= tol.zero))


def count_volumes(volumes, camera_matrix, depth, width, height, mode="auto", skip=None,
                  tol: Tolerance = TOL):
    """The +1/-1 count of shadow-volume faces at every camera pixel.

    Parameters
    ----------
    volumes : list of ShadowVolume
    camera_matrix : (4, 4) float64
        World to clip space.
    depth : (h, w) float64
        NDC depth of the visible surface (from :func:`addon.core.raster.rasterize`).
    mode : {'auto', 'zpass', 'zfail'}
        z-pass counts the faces between the eye and the visible point, +1 where the
        camera sees a face's outside (entering) and -1 where it sees its inside; z-fail
        counts those behind the point the other way round, which needs closed volumes
        but not the eye to be outside them.  'auto' takes z-pass for each volume that
        lies wholly in front of the near plane and z-fail for the others.
    skip : list of (h, w) bool or None, optional
        Per volume, pixels where it is not counted (see :func:`self_shadow_skip`).

    Returns
    -------
    count : (h, w) int64
        How many volumes hold each visible point; shadowed where positive.
    used : list of str
        The count each volume was given.
    """
    count = np.zeros(width * height)
    flat_depth = np.asarray(depth, dtype=np.float64).reshape(-1)
    matrix = np.asarray(camera_matrix, dtype=np.float64)
    used = []
    for i, volume in enumerate(volumes):
        if volume.empty:
            used.append("none")
            continue
        how = mode if mode != "auto" else ("zfail" if needs_zfail(volume, matrix, tol) else "zpass")
        used.append(how)
        clip = volume.vertices @ matrix.T
        pixels, weights = [], []
        # The near cap is the caster's own light-facing surface, which the camera sees
        # (or sees something nearer than): it is never in front of the visible point.  So
        # z-pass can leave it out and z-fail counts all of it, with no depth test to get
        # wrong where the cap and the surface coincide.
        if how == "zfail":
            for pix, _, _, front in fragment_batches(clip, volume.faces[:volume.n_cap], width, height,
                                                     far_clip=False, tol=tol):
                pixels.append(pix)
                weights.append(np.where(front, -1.0, 1.0))
        # An open caster's volume has each terminator side twice (once from its light-
        # facing faces, once from the others turned round): the same triangle, drawn once
        # and counted as often as it occurs.
        rest, times = np.unique(volume.faces[volume.n_cap:], axis=0, return_counts=True)
        for pix, z, face, front in fragment_batches(clip, rest, width, height, far_clip=False, tol=tol):
            behind = z >= flat_depth[pix] - tol.depth
            sel = behind if how == "zfail" else ~behind
            entering = front[sel]
            pixels.append(pix[sel])
            sign = np.where(entering, -1.0, 1.0) if how == "zfail" else np.where(entering, 1.0, -1.0)
            weights.append(sign * times[face[sel]])
        own = np.zeros(width * height)
        if pixels:
            own = np.bincount(np.concatenate(pixels), weights=np.concatenate(weights), minlength=width * height)
        if skip is not None and skip[i] is not None:
            own[np.asarray(skip[i]).reshape(-1)] = 0.0
        count += own
    return np.rint(count).astype(np.int64).reshape(height, width), used


def self_shadow_skip(owner, face_facing, visible_face, index):
    """Pixels where object ``index``'s own volume should not count: those that show one
    of its faces turned away from the light.

    Such a point lies in its own object's volume by construction, and is outside the
    lit domain anyway unless smooth shading lights it; there Cycles moves its shadow
    rays off the surface (the shadow-terminator offset) and calls it lit, and so do we.

    Parameters
    ----------
    owner : (h, w) int64
        Object index at each pixel, -1 for none.
    face_facing : (m,) int8
        :func:`addon.core.silhouette.facing_sign` of the rasterized faces.
    visible_face : (h, w) int64
        Face index at each pixel, -1 for none.
    index : int
    """
    facing = np.where(visible_face >= 0, face_facing[np.maximum(visible_face, 0)], 1)
    return (owner == index) & (facing <= 0)
