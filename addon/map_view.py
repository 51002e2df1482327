"""The shadow map's default resolution, from what the scene camera sees: the camera's
visible points and their pixels' world size, read here, and the rule of
addon.core.shadow_map (receiver_pixels, map_resolution) applied to them."""
import numpy as np

from . import scene_read
from .core.raster import rasterize, to_clip

#: The fixed default the view rule replaced: for a scene with no camera to size from,
#: and the least the rule picks.  Small renders with small shadows have most of their
#: shadow pixels on an edge, where two texels a pixel are not enough for the IoU they
#: had at 2048; the rule only ever asks for more.
FALLBACK = 2048


def resolution_from_view(scene, depsgraph, probe_views, target):
    """``(resolution setting, note)`` for the map whose views are ``probe_views`` (any
    resolution: only their extents count), so that the receivers the camera sees get
    the texels per pixel the accuracy ``target`` asks for.  A cube map's setting is twice
    its faces' size, as the Resolution setting is."""
    from .core.shadow_map import MAP_SIZES, map_resolution, needed_texels, receiver_pixels, texels_per_pixel
    if scene.camera is None:
        return FALLBACK, f"{FALLBACK} (no camera to size it from)"
    size = scene_read.render_size(scene)
    from .masks import merged_once
    vertices, faces, _ = merged_once(scene_read.camera_meshes(scene), depsgraph)
    matrix = scene_read.camera_matrix(scene, depsgraph, size)
    raster = rasterize(to_clip(matrix, vertices), faces, size[0], size[1])
    covered = raster.covered.reshape(-1)
    if not covered.any():
        return FALLBACK, f"{FALLBACK} (the camera sees no receiver)"
    pix = np.flatnonzero(covered)
    here = _unproject(matrix, raster.depth, size, 0.5, pix)
    # A pixel's world size at each point: its right-hand neighbour's ray at the same depth.
    pixel = np.linalg.norm(_unproject(matrix, raster.depth, size, 1.5, pix) - here, axis=1)
    counts = [c for c in (receiver_pixels(v, here, pixel) for v in probe_views) if c is not None]
    if not counts:
        return FALLBACK, f"{FALLBACK} (no receiver the camera sees is in the light's view)"
    across = max(counts)
    per_view = map_resolution(across, target, tuple(s for s in MAP_SIZES if s >= FALLBACK))
    need = needed_texels(across, target)
    setting = 2 * per_view if len(probe_views) == 6 else per_view
    note = (f"{setting} from the view: {across:.0f} camera pixels across the map on average over what it sees, "
            f"{texels_per_pixel(target):g} texels a pixel for IoU {target:g}, at least {FALLBACK}")
    if need > MAP_SIZES[-1]:
        note += f"; it asks for {need:.0f}, past the largest size: the mask is coarser than the target"
    return setting, note


def _unproject(matrix, depth, size, dx, pix):
    """World points ``(k, 3)`` at ``dx`` pixels right of the left edge of each pixel of
    ``pix`` (flat indices), at its depth."""
    from .core.raster import unproject
    return unproject(np.linalg.inv(matrix), depth, pix, size[0], size[1], dx)
