"""The cameras ``compare --cameras N`` looks from: every camera of the .blend, or the
scene camera orbited round the scene."""
import contextlib
import math

import numpy as np

#: Name prefix of the temporary orbit cameras (removed again by :func:`remove_orbits`).
ORBIT_PREFIX = "Umbra Orbit "


def scene_centre(scene):
    """World centre ``(3,)`` of the bounding box of everything a render shows."""
    from addon import scene_read
    depsgraph = scene.view_layers[0].depsgraph
    boxes = list(scene_read.scene_boxes(scene, depsgraph).values())
    if not boxes:
        return np.zeros(3)
    corners = np.concatenate(boxes)
    return 0.5 * (corners.min(axis=0) + corners.max(axis=0))


def camera_views(scene, count):
    """``count`` camera objects, the scene camera first.

    With two or more cameras in the scene, those (up to ``count``); otherwise the scene
    camera and ``count - 1`` copies of it turned round the vertical axis through the
    scene's centre by equal steps of ``360 / count`` degrees, each keeping its view of the
    centre (a rotation of the whole camera about that axis).
    """
    import bpy
    from mathutils import Matrix, Vector
    # World matrices of objects made in this script are only worked out on an update.
    bpy.context.view_layer.update()
    cameras = [scene.camera] + [o for o in scene.objects if o.type == 'CAMERA' and o != scene.camera]
    if len(cameras) >= 2 or count <= 1:
        return cameras[:max(count, 1)]
    centre = Vector(scene_centre(scene))
    views = [scene.camera]
    for k in range(1, count):
        angle = 2.0 * math.pi * k / count
        turn = Matrix.Translation(centre) @ Matrix.Rotation(angle, 4, 'Z') @ Matrix.Translation(-centre)
        copy = bpy.data.objects.new(f"{ORBIT_PREFIX}{k}", scene.camera.data)
        copy.matrix_world = turn @ scene.camera.matrix_world
        scene.collection.objects.link(copy)
        views.append(copy)
    bpy.context.view_layer.update()
    return views


def remove_orbits():
    """Delete the temporary orbit cameras."""
    import bpy
    for obj in [o for o in bpy.data.objects if o.name.startswith(ORBIT_PREFIX)]:
        bpy.data.objects.remove(obj)


@contextlib.contextmanager
def looking_from(scene, camera):
    """Make ``camera`` the scene camera for the ``with`` block, then put the old one back."""
    import bpy
    first = scene.camera
    scene.camera = camera
    bpy.context.view_layer.update()
    try:
        yield camera
    finally:
        scene.camera = first
        bpy.context.view_layer.update()
