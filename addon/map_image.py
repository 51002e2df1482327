"""A shadow map as a Blender image a user can look at: grey depth, near dark, far and
empty white; a cube map laid out as a cross."""
import numpy as np

#: Widest image written; larger maps are shown subsampled (the map itself is not).
MAX_IMAGE_WIDTH = 2048


def image_name(light_name):
    return f"Umbra Shadow Map: {light_name}"


def write_map_image(name, shadow_map):
    """Write ``shadow_map`` into the float image ``name`` (created or replaced)."""
    import bpy

    from .core.shadow_map import cross_layout
    tiles = []
    for d in shadow_map.depths:
        finite = np.isfinite(d)
        lo, hi = (float(d[finite].min()), float(d[finite].max())) if finite.any() else (0.0, 1.0)
        tiles.append(np.where(finite, (d - lo) / max(hi - lo, 1e-300), 1.0))
    grey = cross_layout(tiles, shadow_map.views)
    step = max(1, int(np.ceil(grey.shape[1] / MAX_IMAGE_WIDTH)))
    grey = grey[::step, ::step]
    height, width = grey.shape
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (width, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=False, float_buffer=True)
    rgba = np.empty((height, width, 4), dtype=np.float32)
    rgba[..., :3] = grey[::-1, :, None]  # Blender's rows run bottom-up
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image
