"""Small builders for the scenes the pipeline makes (built-in scenes, benchmark scenes)."""
import math

import numpy as np


def empty_scene():
    """Reset Blender to an empty file; Umbra's classes stay registered."""
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene


def mesh_object(scene, name, vertices, faces):
    """A mesh object from ``vertices (n, 3)`` and equal-sized ``faces (m, k)``, via foreach_set."""
    import bpy
    vertices = np.asarray(vertices, dtype=np.float32)
    faces = np.asarray(faces, dtype=np.int32)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(vertices))
    mesh.loops.add(faces.size)
    mesh.polygons.add(len(faces))
    mesh.vertices.foreach_set("co", vertices.ravel())
    mesh.loops.foreach_set("vertex_index", faces.ravel())
    mesh.polygons.foreach_set("loop_start", np.arange(0, faces.size, faces.shape[1], dtype=np.int32))
    mesh.update(calc_edges=True)
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def grid(scene, name, size, cells):
    """A square ground of ``size`` on a side, ``cells`` x ``cells`` quads, at z = 0."""
    xs = np.linspace(-size / 2.0, size / 2.0, cells + 1)
    x, y = np.meshgrid(xs, xs)
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i = np.arange((cells + 1) ** 2).reshape(cells + 1, cells + 1)
    quads = np.stack([i[:-1, :-1], i[:-1, 1:], i[1:, 1:], i[1:, :-1]], axis=-1).reshape(-1, 4)
    return mesh_object(scene, name, v, quads)


def plane(scene, name, size, location=(0, 0, 0)):
    h = size / 2.0
    v = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]]) + np.asarray(location)
    return mesh_object(scene, name, v, [[0, 1, 2, 3]])


def uv_sphere_arrays(segments, rings, radius=1.0, centre=(0, 0, 0)):
    """A UV sphere as ``(vertices (n, 3), triangles (m, 3))``, outward-facing, with
    ``2 * segments * (rings - 1)`` triangles."""
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    vertices = np.vstack([[0, 0, 1], ring, [0, 0, -1]]) * radius + np.asarray(centre, dtype=np.float64)
    j = np.arange(segments)
    jn = (j + 1) % segments
    top = np.stack([np.zeros(segments, int), 1 + j, 1 + jn], 1)
    i = np.arange(rings - 2)[:, None]
    a, b = 1 + i * segments + j, 1 + i * segments + jn
    quads_a = np.stack([a, a + segments, b + segments], -1).reshape(-1, 3)
    quads_b = np.stack([a, b + segments, b], -1).reshape(-1, 3)
    last, base = len(vertices) - 1, 1 + (rings - 2) * segments
    bottom = np.stack([base + j, np.full(segments, last), base + jn], 1)
    return vertices, np.concatenate([top, quads_a, quads_b, bottom]).astype(np.int64)


def uv_sphere(scene, name, segments, rings, radius=1.0, centre=(0, 0, 0)):
    v, f = uv_sphere_arrays(segments, rings, radius, centre)
    obj = mesh_object(scene, name, v, f)
    obj.data.shade_smooth()
    return obj


def sun(scene, name, elevation_deg, azimuth_deg, strength=3.0):
    """A sun whose light comes from ``elevation_deg`` above the horizon, ``azimuth_deg`` from +X."""
    import bpy
    data = bpy.data.lights.new(name, 'SUN')
    data.energy = strength
    data.angle = 0.0
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    towards = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    obj.rotation_mode = 'QUATERNION'
    obj.rotation_quaternion = _rotation_z_to(towards)
    return obj


def point_light(scene, name, location, power=1000.0):
    import bpy
    data = bpy.data.lights.new(name, 'POINT')
    data.energy = power
    data.shadow_soft_size = 0.0
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    scene.collection.objects.link(obj)
    return obj


def camera(scene, location, target, lens=35.0, size=(256, 256)):
    import bpy
    data = bpy.data.cameras.new("Camera")
    data.lens = lens
    obj = bpy.data.objects.new("Camera", data)
    obj.location = location
    obj.rotation_mode = 'QUATERNION'
    # A camera looks along its local -Z.
    obj.rotation_quaternion = _rotation_look(np.asarray(target, float) - np.asarray(location, float))
    scene.collection.objects.link(obj)
    scene.camera = obj
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    return obj


def _rotation_z_to(direction):
    from mathutils import Vector
    return Vector(direction).to_track_quat('Z', 'Y')


def _rotation_look(direction):
    from mathutils import Vector
    return Vector(direction).to_track_quat('-Z', 'Y')


def merged_arrays(parts):
    """``(vertices, faces)`` of several ``(vertices, faces)`` parts as one, each part's
    faces renumbered past the vertices before it."""
    vs, fs, n = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(np.asarray(f) + n)
        n += len(v)
    return np.vstack(vs), np.vstack(fs)
