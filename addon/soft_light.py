"""Soft shadows in Blender: a light object's size, its samples as core Lights, and the
object posed as each sample in turn, so that any method (its operator or its mask) sees a
hard light there."""
import contextlib

import numpy as np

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


def visible_shading(scene, depsgraph, size=None):
    """What the camera sees at each pixel, for weighting soft-shadow samples: world
    ``points`` ``(h * w, 3)``, unit shading ``normals`` ``(h * w, 3)`` (smooth faces'
    corner normals blended, as Cycles shades them) and ``covered`` ``(h * w,) bool``."""
    from .camera_view import visible_surface
    meshes = scene_read.camera_meshes(scene)
    seen = visible_surface(scene, depsgraph, meshes, size)
    covered = seen.covered
    points = np.zeros((len(covered), 3))
    normals = np.zeros((len(covered), 3))
    if not covered.any():
        return points, normals, covered
    corner = np.concatenate([scene_read.world_corner_normals(o, depsgraph, np.arange(np.sum(seen.owners == i)))
                             for i, o in enumerate(meshes)])
    n = np.einsum("pj,pjk->pk", seen.weights, corner[seen.face])
    points[covered] = seen.points
    normals[covered] = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return points, normals, covered


def sample_weights(shading, samples, shape):
    """``(k, h, w)``: each light sample's share of the light at each pixel, the cosine of
    its direction to the shading normal (0 where it is below the surface), as a diffuse
    surface weighs the parts of a light with a size."""
    points, normals, covered = shading
    out = np.zeros((len(samples),) + tuple(shape))
    for k, light in enumerate(samples):
        cos = np.einsum("ij,ij->i", normals, light.directions_to_light(points))
        out[k] = np.where(covered, np.maximum(cos, 0.0), 0.0).reshape(shape)
    return out


def averaged_visibility(scene, depsgraph, samples, shadows, size):
    """Visibility ``(h, w)`` from the hard ``shadows`` of the light ``samples``: averaged,
    each sample weighted at each pixel by its cosine to the shading normal there (see
    :func:`sample_weights`), for the camera view of ``size`` ``(w, h)``."""
    from .core.soft import average_visibility
    weights = sample_weights(visible_shading(scene, depsgraph, size), samples, (size[1], size[0]))
    return average_visibility(shadows, weights)
