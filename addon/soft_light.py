"""Soft shadows in Blender: a light object's size, its samples as core Lights, and the
object posed as each sample in turn, so that any method (its operator or its mask) sees a
hard light there."""
import contextlib

from . import scene_read


def light_size(light_obj):
    """The light's size as ``addon.core.soft.light_samples`` takes it: a sun's angular
    diameter (radians), a point or spot light's radius, half an area light's larger side."""
    data = light_obj.data
    if data.type == 'SUN':
        return float(data.angle)
    if data.type == 'AREA':
        return 0.5 * float(max(data.size, data.size_y if data.shape in ('RECTANGLE', 'ELLIPSE') else data.size))
    return float(data.shadow_soft_size)


def sample_lights(scene, depsgraph, light_obj, n):
    """``n`` core Lights spread over ``light_obj``'s size: a sun's cone of directions, a
    lamp's ball of positions that looks like a disc of its radius from every point."""
    from .core.soft import light_samples
    light = scene_read.light_of(light_obj, depsgraph)
    return light_samples(light, light_size(light_obj), n)


def _matrix_for(light_obj, sample):
    """A world matrix for ``light_obj`` that makes it the hard light ``sample``."""
    from mathutils import Matrix, Vector
    matrix = light_obj.matrix_world.copy()
    if sample.kind == 'SUN':
        # A sun shines along its local -Z, so +Z goes towards the light.
        z = Vector(sample.vector).normalized()
        helper = Vector((1.0, 0.0, 0.0)) if abs(z.x) < 0.9 else Vector((0.0, 1.0, 0.0))
        x = helper.cross(z).normalized()
        y = z.cross(x)
        rotation = Matrix((x, y, z)).transposed().to_4x4()
        return Matrix.Translation(matrix.translation) @ rotation
    matrix.translation = Vector(sample.vector)
    return matrix


@contextlib.contextmanager
def posed_as(light_obj, sample):
    """The ``with`` block sees ``light_obj`` as the hard light ``sample``; afterwards the
    object is as it was (its size is not touched: the methods treat every light as hard)."""
    import bpy
    kept = light_obj.matrix_world.copy()
    light_obj.matrix_world = _matrix_for(light_obj, sample)
    bpy.context.view_layer.update()
    try:
        yield sample
    finally:
        light_obj.matrix_world = kept
        bpy.context.view_layer.update()
