"""The scene camera's view through Umbra's own rasterizer, pixel for pixel with Cycles."""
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

