"""The scene camera's view through Umbra's own rasterizer, pixel for pixel with Cycles."""
from dataclasses import dataclass

import numpy as np

from . import scene_read


def camera_raster(scene, depsgraph, objects, size=None):
    """Rasterize ``objects`` from the scene camera.

    Returns ``(raster, owner)``: ``raster`` an ``addon.core.raster.Raster`` whose images
    are ``(h, w)`` with row 0 at the top, and ``owner (h, w) int64``, the index into
    ``objects`` of the object seen at each pixel (-1 for none).
    """
    from .core.raster import rasterize, to_clip
    width, height = size or scene_read.render_size(scene)
    vertices, faces, owners = scene_read.merged_triangles(objects, depsgraph)
    clip = to_clip(scene_read.camera_matrix(scene, depsgraph, (width, height)), vertices)
    raster = rasterize(clip, faces, width, height)
    owner = np.where(raster.covered, owners[np.maximum(raster.face, 0)] if len(owners) else -1, -1)
    return raster, owner


@dataclass
class VisibleSurface:
    """What the scene camera sees of ``objects``: ``covered`` ``(h * w,) bool``; for the
    covered pixels, ``face`` ``(k,) int64`` (into ``faces``), world ``points`` ``(k, 3)``
    and ``weights`` ``(k, 3)``, their barycentric weights in that face; and the merged
    ``vertices``, ``faces`` and ``owners`` (see ``scene_read.merged_triangles``)."""

    covered: np.ndarray
    face: np.ndarray
    points: np.ndarray
    weights: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    owners: np.ndarray


def visible_surface(scene, depsgraph, objects, size=None):
    """The :class:`VisibleSurface` of ``objects`` from the scene camera at ``size``."""
    from .core.fragment_mesh import barycentric
    from .core.raster import rasterize, to_clip
    from .masks import _unproject
    size = size or scene_read.render_size(scene)
    vertices, faces, owners = scene_read.merged_triangles(objects, depsgraph)
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    raster = rasterize(to_clip(matrix, vertices), faces, size[0], size[1])
    covered = raster.covered.reshape(-1)
    face = raster.face.reshape(-1)[covered]
    points = _unproject(matrix, raster.depth, size, np.flatnonzero(covered))
    weights = barycentric(points, vertices[faces[face]]) if len(face) else np.zeros((0, 3))
    return VisibleSurface(covered, face, points, weights, vertices, faces, owners)
