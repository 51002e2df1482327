"""A shadow map as a Blender image a user can look at: grey depth, near dark, far and
empty white; a cube map laid out as a cross."""
import numpy as np

#: Widest image written; larger maps are shown subsampled (the map itself is not).
MAX_IMAGE_WIDTH = 2048


def image_name(light_name):
    return f"Umbra Shadow Map: {light_name}"


def write_map_image(name, shadow_map):
    """Write ``shadow_map`` into the float image ``name`` (created or replaced)."""
    from .core.shadow_map import cross_layout
    from .mesh_write import grey_image
    tiles = []
    for d in shadow_map.depths:
        finite = np.isfinite(d)
        lo, hi = (float(d[finite].min()), float(d[finite].max())) if finite.any() else (0.0, 1.0)
        tiles.append(np.where(finite, (d - lo) / max(hi - lo, 1e-300), 1.0))
    grey = cross_layout(tiles, shadow_map.views)
    step = max(1, int(np.ceil(grey.shape[1] / MAX_IMAGE_WIDTH)))
    return grey_image(name, grey[::step, ::step])
