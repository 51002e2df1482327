"""Scanned-style models and the scenes that light them: the public scans in
../shared/models (a bunny, Spot the cow) when present, and self-made meshes with the
same trouble (smooth, curved, shadowing themselves): a noise-displaced sphere, a
subdivided Suzanne, an arcade of arches.

The array builders are pure numpy; the scene builders need bpy.  Each scene is small
enough for a test at 96-128 pixels and large enough for the benchmark at 512.
"""
import math
import os

import numpy as np

from . import scene_build as sb

#: The shared models folder, beside the project's root.
MODELS = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", "shared", "models"))


def model_path(name):
    """Path of ``<name>.obj`` in the shared models folder, or None where it is absent."""
    path = os.path.join(MODELS, f"{name}.obj")
    return path if os.path.isfile(path) else None


def icosphere_arrays(subdivisions=4, radius=1.0, centre=(0, 0, 0)):
    """An icosphere: ``(vertices (n, 3), faces (20 * 4**subdivisions, 3))``, outward-facing."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        mid = v[unique].mean(axis=1)
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(f)
        a, b, c = inverse[:m] + len(v), inverse[m:2 * m] + len(v), inverse[2 * m:] + len(v)
        v = np.vstack([v, mid])
        f = np.concatenate([np.stack([f[:, 0], a, c], 1), np.stack([f[:, 1], b, a], 1),
                            np.stack([f[:, 2], c, b], 1), np.stack([a, b, c], 1)])
    return v * radius + np.asarray(centre, dtype=np.float64), f


def noise_sphere_arrays(subdivisions=5, radius=1.0, amplitude=0.3, waves=16, seed=3, centre=(0, 0, 0)):
    """An icosphere displaced along its normals by a sum of ``waves`` random plane waves
    (a smooth, lumpy, self-shadowing surface like a scanned stone): ``(vertices, faces)``."""
    v, f = icosphere_arrays(subdivisions)
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(waves, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    freq = rng.uniform(2.0, 7.0, waves)
    phase = rng.uniform(0, 2 * np.pi, waves)
    bumps = np.sin((v @ directions.T) * freq + phase) / np.sqrt(waves)
    r = radius * (1.0 + amplitude * bumps.sum(axis=1))
    return v * r[:, None] + np.asarray(centre, dtype=np.float64), f


def arch_arrays(span=1.6, height=1.2, width=0.3, depth=0.5, segments=24, centre=(0, 0, 0)):
    """One arch: a rectangular section ``width`` x ``depth`` swept up a pillar, over a
    half circle of diameter ``span`` and down the other pillar (in the xz plane, feet at
    z = 0), closed at its feet: ``(vertices, quads (m, 4))``."""
    r = span / 2.0
    rise = max(height - r, 0.0)
    # The path: up the left pillar, the half circle, down the right one; each point's
    # normal in the xz plane.
    angles = np.linspace(np.pi, 0.0, segments + 1)
    path = [np.array([-r, 0.0]), np.array([-r, rise])] + [np.array([r * math.cos(a), rise + r * math.sin(a)])
                                                          for a in angles[1:-1]] + [np.array([r, rise]),
                                                                                    np.array([r, 0.0])]
    normals = [np.array([-1.0, 0.0])] * 2 + [np.array([math.cos(a), math.sin(a)]) for a in angles[1:-1]] \
        + [np.array([1.0, 0.0])] * 2
    rings = []
    for p, n in zip(path, normals):
        ring = []
        for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            xz = p + s * width / 2.0 * n
            ring.append([xz[0], t * depth / 2.0, xz[1]])
        rings.append(ring)
    v = np.array(rings, dtype=np.float64).reshape(-1, 3)
    quads = []
    for i in range(len(rings) - 1):
        a, b = 4 * i, 4 * (i + 1)
        for k in range(4):
            k1 = (k + 1) % 4
            quads.append([a + k, b + k, b + k1, a + k1])
    last = 4 * (len(rings) - 1)
    quads.append([0, 1, 2, 3])
    quads.append([last + 3, last + 2, last + 1, last])
    v = v + np.asarray(centre, dtype=np.float64)
    # Orient outward: the signed volume of a closed, outward mesh is positive.
    q = np.array(quads, dtype=np.int64)
    tri = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    vol = np.einsum("ij,ij->i", v[tri[:, 0]], np.cross(v[tri[:, 1]], v[tri[:, 2]])).sum()
    return v, (q[:, ::-1] if vol < 0 else q)


def arcade_arrays(arches=4, **kw):
    """A row of ``arches`` arches along x, touching: ``(vertices, quads)``."""
    span = kw.get("span", 1.6) + kw.get("width", 0.3)
    parts = [arch_arrays(centre=(i * span - (arches - 1) * span / 2.0, 0, 0), **kw) for i in range(arches)]
    return sb.merged_arrays(parts)


# --- Objects in a scene (bpy) ---------------------------------------------------------

def _smooth(obj):
    obj.data.shade_smooth()
    return obj


def _fit(obj, size, location):
    """Scale ``obj`` to ``size`` across its largest side and stand it on ``location``
    (its lowest point there, centred in x and y)."""
    import bpy
    from mathutils import Vector
    bpy.context.view_layer.update()
    corners = np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box])
    scale = size / max(float(np.ptp(corners, axis=0).max()), 1e-9)
    obj.scale = [s * scale for s in obj.scale]
    bpy.context.view_layer.update()
    corners = np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box])
    low = np.array([corners[:, 0].mean(), corners[:, 1].mean(), corners[:, 2].min()])
    obj.location = Vector(obj.location) + Vector(np.asarray(location, float) - low)
    bpy.context.view_layer.update()
    return obj


def model(scene, name, size=2.0, location=(0, 0, 0), decimate=None, rotation_z=0.0):
    """The shared model ``name`` (bunny, spot) imported upright, smooth-shaded, scaled to
    ``size`` and stood at ``location``; ``decimate`` (a ratio) adds a render-time
    Decimate modifier.  None where the model is absent."""
    import bpy
    path = model_path(name)
    if path is None:
        return None
    before = set(bpy.data.objects)
    bpy.ops.wm.obj_import(filepath=path, forward_axis='NEGATIVE_Z', up_axis='Y')
    obj = next(o for o in bpy.data.objects if o not in before)
    if obj.name not in scene.collection.objects and scene.name != bpy.context.scene.name:
        scene.collection.objects.link(obj)
    obj.name = name.capitalize()
    obj.rotation_euler[2] += math.radians(rotation_z)
    _smooth(obj)
    if decimate:
        mod = obj.modifiers.new("Decimate", 'DECIMATE')
        mod.ratio = decimate
    obj.select_set(False)
    return _fit(obj, size, location)


def noise_sphere(scene, name="Stone", size=2.0, location=(0, 0, 0), subdivisions=5, seed=3):
    v, f = noise_sphere_arrays(subdivisions, seed=seed)
    return _fit(_smooth(sb.mesh_object(scene, name, v, f)), size, location)


def suzanne(scene, name="Suzanne", size=2.0, location=(0, 0, 0), levels=2):
    """Blender's Suzanne, smooth, with a Subdivision Surface of ``levels`` at render."""
    import bpy
    bpy.ops.mesh.primitive_monkey_add()
    obj = bpy.context.active_object
    obj.name = name
    mod = obj.modifiers.new("Subdivision", 'SUBSURF')
    mod.levels, mod.render_levels = 1, levels
    _smooth(obj)
    obj.select_set(False)
    return _fit(obj, size, location)


def arcade(scene, name="Arcade", arches=4, location=(0, 0, 0), segments=24):
    """An arcade whose curved faces (intrados, extrados, pillars' sides) are smooth and
    whose flat front, back and feet are sharp, as an architect would shade it."""
    v, f = arcade_arrays(arches, segments=segments)
    obj = _smooth(sb.mesh_object(scene, name, v + np.asarray(location, float), f))
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    flat = (np.abs(n[:, 1]) > 0.9) | (np.abs(n[:, 2]) > 0.999)
    sharp = obj.data.attributes.get("sharp_face") or obj.data.attributes.new("sharp_face", 'BOOLEAN', 'FACE')
    sharp.data.foreach_set("value", flat)
    obj.data.update()
    return obj


def spot_light(scene, name, location, target, angle_deg=60.0, power=2000.0):
    """A spot light of zero size at ``location`` aimed at ``target``, cone ``angle_deg``."""
    import bpy
    data = bpy.data.lights.new(name, 'SPOT')
    data.energy, data.shadow_soft_size = power, 0.0
    data.spot_size, data.spot_blend = math.radians(angle_deg), 0.0
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    obj.rotation_mode = 'QUATERNION'
    obj.rotation_quaternion = sb._rotation_look(np.asarray(target, float) - np.asarray(location, float))
    scene.collection.objects.link(obj)
    return obj


# --- The scenes -----------------------------------------------------------------------

def _ground(scene, size=8.0):
    return sb.plane(scene, "Ground", size)


def bunny_sun(scene, size=(256, 256), decimate=None):
    """The bunny on a ground under a sun 35 degrees up (its head and ears shadow its back)."""
    if model(scene, "bunny", 2.0, decimate=decimate, rotation_z=20.0) is None:
        return None
    _ground(scene)
    sb.sun(scene, "Sun", 35.0, -20.0)
    sb.camera(scene, (3.4, -3.6, 2.6), (0, 0, 0.7), lens=55.0, size=size)
    return scene


def spot_wall(scene, size=(256, 256), decimate=None):
    """Spot the cow before a wall, lit by a spot light from the front and side."""
    if model(scene, "spot", 2.0, decimate=decimate, rotation_z=-30.0) is None:
        return None
    _ground(scene)
    wall = sb.plane(scene, "Wall", 8.0)
    wall.rotation_euler[0] = math.radians(90.0)
    wall.location = (0, 1.6, 0)
    spot_light(scene, "Spot", (2.2, -3.0, 3.0), (0, 0.4, 0.6), 70.0)
    sb.camera(scene, (1.0, -5.0, 2.4), (0, 0.3, 0.8), lens=40.0, size=size)
    return scene


def stone_point(scene, size=(256, 256), subdivisions=5):
    """A noise-displaced sphere under a point light close to it."""
    _ground(scene)
    noise_sphere(scene, "Stone", 2.0, (0, 0, 0.0), subdivisions)
    sb.point_light(scene, "Lamp", (2.4, -1.2, 2.0))
    sb.camera(scene, (3.2, -4.0, 2.8), (0, 0, 0.8), lens=40.0, size=size)
    return scene


def suzanne_tilted(scene, size=(256, 256), levels=2):
    """A subdivided Suzanne over a tilted ground, a sun low from the front and side (brows,
    nose and ears shadow the face)."""
    ground = _ground(scene)
    ground.rotation_euler = (math.radians(12.0), math.radians(-8.0), 0.0)
    obj = suzanne(scene, "Suzanne", 2.0, (0, 0, 0.4), levels)
    obj.rotation_euler[0] = math.radians(20.0)
    sb.sun(scene, "Sun", 30.0, -50.0)
    sb.camera(scene, (1.0, -5.0, 2.6), (0, 0, 1.0), lens=40.0, size=size)
    return scene


def group(scene, size=(256, 256), decimate=None):
    """Several models shadowing each other under one sun: the bunny and Spot where
    present, a stone, Suzanne and an arcade always."""
    _ground(scene, 10.0)
    model(scene, "bunny", 1.6, (-1.2, 0.6, 0), decimate, 20.0)
    model(scene, "spot", 1.4, (1.3, 0.8, 0), decimate, -40.0)
    noise_sphere(scene, "Stone", 1.0, (0.0, -0.4, 0), 4)
    suzanne(scene, "Suzanne", 1.0, (1.2, -1.0, 0.0), 1)
    arcade(scene, "Arcade", 3, (0, 2.4, 0))
    sb.sun(scene, "Sun", 32.0, 160.0)
    sb.camera(scene, (3.0, -6.0, 3.8), (0, 0.3, 0.6), lens=35.0, size=size)
    return scene


def arcade_sun(scene, size=(256, 256), segments=24):
    """An arcade of smooth arches under a low sun along the row: each arch shadows the next."""
    _ground(scene)
    arcade(scene, "Arcade", 4, segments=segments)
    sb.sun(scene, "Sun", 28.0, 15.0)
    sb.camera(scene, (2.5, -5.0, 2.6), (0, 0, 0.8), lens=35.0, size=size)
    return scene


#: The issue's table of scans: name -> builder (scene, size) -> scene or None (model absent).
SCAN_SCENES = {"bunny_sun": bunny_sun, "spot_wall": spot_wall, "stone_point": stone_point,
               "suzanne_tilted": suzanne_tilted, "group": group, "arcade_sun": arcade_sun}


def build(name, size=(256, 256), **kw):
    """An empty scene with the scan scene ``name``; None where a model it needs is absent."""
    scene = sb.empty_scene()
    return SCAN_SCENES[name](scene, size, **kw)
