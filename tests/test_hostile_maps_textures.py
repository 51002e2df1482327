"""Hostile input for the shadow map and the texture bakes (issue 16 items 8, 10 and 16),
each against Cycles or against the rule the bake promises."""
import math

import numpy as np
import pytest

from pipeline import scene_build as sb

SIZE = (128, 128)


def _map_against_cycles(bpy, scene, size=SIZE):
    """The shadow map's mask at the scene's settings against the Cycles reference:
    ``(iou, false shadow pixels, false lit pixels, reference shadow pixels)``."""
    from addon import masks, scene_read
    from addon.core.metrics import compare_masks
    from pipeline.reference import render_visibility
    depsgraph = bpy.context.evaluated_depsgraph_get()
    light, shadow_map = masks.shadow_map_pass1(scene, depsgraph)
    shadow, _ = masks.shadow_map_mask(scene, depsgraph, light, shadow_map, size)
    ref = render_visibility(scene, scene_read.chosen_light(scene), size)
    iou = compare_masks(shadow, ref.shadow, ref.domain)["iou"]
    false_shadow = int((shadow & ~ref.shadow & ref.domain).sum())
    false_lit = int((~shadow & ref.shadow & ref.domain).sum())
    return iou, false_shadow, false_lit, int(ref.shadow.sum())


def _unwelded(scene, name, vertices, faces):
    """Every face with its own corners: no vertex is shared."""
    faces = np.asarray(faces)
    return sb.mesh_object(scene, name, np.asarray(vertices)[faces.reshape(-1)],
                          np.arange(faces.size).reshape(faces.shape))


def _box(size, centre):
    h = np.asarray(size, dtype=np.float64) / 2.0
    v = np.array([[x, y, z] for z in (-1, 1) for y in (-1, 1) for x in (-1, 1)], dtype=np.float64) * h + centre
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return v, np.array(quads)


def test_a_sun_one_degree_up_leaves_a_lit_ground_lit(bpy_module, scene):
    # Issue 16 item 8: the ground's depth changes by tan(89 deg) = 57 texels across a
    # texel; a slope factor capped at tan 10 marked thousands of its pixels as shadow.
    sb.plane(scene, "Ground", 10.0)
    sb.sun(scene, "Sun", 1.0, 30.0)
    sb.camera(scene, (0, -9, 5), (0, 0, 0), size=SIZE)
    iou, false_shadow, _, ref_shadow = _map_against_cycles(bpy_module, scene)
    assert ref_shadow == 0
    assert false_shadow == 0 and iou == 1.0


def _grazed_wall_scene(scene, wall):
    """A wall facing the camera (-y), lit by a sun 1 degree off its plane, and a ground."""
    sb.plane(scene, "Ground", 16.0)
    wall(scene)
    # The wall's normal is -y: a sun from azimuth -1 degree, 20 up, meets it at
    # cos = cos(20) sin(1) = 0.016, tan 60.
    sb.sun(scene, "Sun", 20.0, -1.0)
    sb.camera(scene, (-1.0, -9.0, 7.0), (-1.5, 0.5, 0.3), size=SIZE)


def _unwelded_wall(scene):
    v, f = _box((4.0, 0.3, 2.4), (0.0, 0.0, 1.2))
    obj = _unwelded(scene, "Unwelded", v, f)
    obj.data.shade_smooth()


def _holed_wall(scene, cells=12):
    xs = np.linspace(-2.0, 2.0, cells + 1)
    zs = np.linspace(0.0, 2.4, cells + 1)
    x, z = np.meshgrid(xs, zs)
    v = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    i = np.arange((cells + 1) ** 2).reshape(cells + 1, cells + 1)
    quads = np.stack([i[:-1, :-1], i[:-1, 1:], i[1:, 1:], i[1:, :-1]], axis=-1).reshape(cells, cells, 4)
    keep = (np.add.outer(np.arange(cells), np.arange(cells)) % 3) != 0
    sb.mesh_object(scene, "Holes", v, quads[keep].reshape(-1, 4))


def _star(scene, points=5, inner=1.0, outer=3.0, height=2.4):
    # A concave star prism, turned so that one lit side faces -y as the wall does.
    n = 2 * points
    angle = np.arange(n) * np.pi / points
    radius = np.where(np.arange(n) % 2 == 0, outer, inner)
    ring = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    # Side 0 (ring 0 to ring 1): turn the star so that its outward normal is -y.
    edge = ring[1] - ring[0]
    normal = math.atan2(-edge[0], edge[1])
    turn = -math.pi / 2 - normal
    c, s = math.cos(turn), math.sin(turn)
    ring = ring @ np.array([[c, s], [-s, c]])
    v = np.vstack([np.column_stack([ring, np.zeros(n)]), np.column_stack([ring, np.full(n, height)]),
                   [[0, 0, 0], [0, 0, height]]])
    faces = []
    for k in range(n):
        j = (k + 1) % n
        faces += [[k, j, n + j], [k, n + j, n + k], [2 * n, j, k], [2 * n + 1, n + k, n + j]]
    obj = sb.mesh_object(scene, "Star", v, faces)
    obj.data.shade_flat()


@pytest.mark.parametrize("wall", [_unwelded_wall, _holed_wall, _star], ids=["unwelded", "holes", "star"])
def test_grazing_lit_surfaces_have_no_acne(bpy_module, scene, wall):
    # Issue 16 item 10: a surface the light meets 1 degree off its plane (tan 60) was
    # speckled with shadow, whatever its mesh (unwelded, with holes, a concave star).
    _grazed_wall_scene(scene, wall)
    _, false_shadow, false_lit, ref_shadow = _map_against_cycles(bpy_module, scene)
    assert ref_shadow > 10
    # A few pixels along the thin shadows' stair-stepped edges, not a speckled wall
    # (before: 162 unwelded, 72 with holes, 20 on the star).
    assert false_shadow <= 8 and false_lit <= 8, (false_shadow, false_lit)


def test_a_scene_at_a_millionth_scale_has_no_acne(bpy_module, scene):
    # Issue 16 item 10: at 1e-6 the faces' normals (cross products of 1e-6 edges) were
    # below the absolute zero of the tolerance, so lit faces lost their slope bias.
    bpy = bpy_module
    ground = sb.plane(scene, "Ground", 8.0)
    ball = sb.uv_sphere(scene, "Ball", 24, 12, 1.0, (0, 0, 1.5))
    ball.data.shade_flat()
    sb.sun(scene, "Sun", 40.0, 20.0)
    cam = sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=SIZE)
    for obj in (ground, ball, cam):
        obj.location = tuple(1e-6 * c for c in obj.location)
    for obj in (ground, ball):
        obj.scale = (1e-6,) * 3
    cam.data.clip_start, cam.data.clip_end = 1e-8, 1e-3
    bpy.context.view_layer.update()
    iou, false_shadow, false_lit, ref_shadow = _map_against_cycles(bpy, scene)
    assert ref_shadow > 200
    assert iou >= 0.99, (iou, false_shadow, false_lit)


def _baked(bpy, obj, s_map, o_map):
    for other in bpy.context.scene.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.umbra.bake_uv(s_map=s_map, o_map=o_map) == {'FINISHED'}
    layer = obj.data.uv_layers[f"Umbra {s_map} {o_map}"]
    uv = np.empty(len(layer.data) * 2)
    layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)


def _axis_corners_against_their_faces(obj, uv):
    """For each corner on the object's z axis: its u and the mean u of its face's other
    corners (taken continuous across the u seam), ``(k, 2)``."""
    mesh = obj.data
    co = np.array([v.co[:] for v in mesh.vertices])
    rxy = np.hypot(co[:, 0], co[:, 1])
    rows = []
    for poly in mesh.polygons:
        loops = list(poly.loop_indices)
        axis = [li for li in loops if rxy[mesh.loops[li].vertex_index] < 1e-6]
        others = np.array([uv[li, 0] for li in loops if li not in axis])
        if not axis or not len(others):
            continue
        if others.max() - others.min() > 0.5:
            others = np.where(others < 0.5, others + 1.0, others)
        rows += [(uv[li, 0], others.mean()) for li in axis]
    return np.array(rows)


@pytest.mark.parametrize("o_map", ["NORMAL", "CENTROID", "INTERMEDIATE"])
def test_sphere_pole_corners_take_their_face_mean(bpy_module, scene, o_map):
    # Issue 16 item 16: on Blender's 16 x 8 UV sphere the poles sit about 1e-8 off the
    # centred axis (float32), past the old 1e-18 test, and took u = 0.75.
    bpy = bpy_module
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    obj = bpy.context.active_object
    pairs = _axis_corners_against_their_faces(obj, _baked(bpy, obj, "SPHERE", o_map))
    assert len(pairs) == 32
    off = np.abs(np.mod(pairs[:, 0] - pairs[:, 1] + 0.5, 1.0) - 0.5)
    assert off.max() < 1e-5, off.max()


@pytest.mark.parametrize("o_map", ["NORMAL", "CENTROID", "INTERMEDIATE"])
def test_cylinder_axis_corners_take_their_face_mean(bpy_module, scene, o_map):
    # Issue 16 item 16: a triangle fan's centre (on the axis) got u = 0.5 whatever its
    # face, up to 0.47 away from the face's other corners.
    bpy = bpy_module
    bpy.ops.mesh.primitive_cylinder_add(vertices=16, end_fill_type='TRIFAN')
    obj = bpy.context.active_object
    uv = _baked(bpy, obj, "CYLINDER", o_map)
    pairs = _axis_corners_against_their_faces(obj, uv)
    assert len(pairs) == 32
    off = np.abs(np.mod(pairs[:, 0] - pairs[:, 1] + 0.5, 1.0) - 0.5)
    assert off.max() < 1e-5, off.max()
    if o_map == "INTERMEDIATE":
        # The cap's centre keeps the cap's height, as every other cap corner does.
        co = np.array([v.co[:] for v in obj.data.vertices])
        corner_vert = np.array([lp.vertex_index for lp in obj.data.loops])
        top = corner_vert[co[corner_vert, 2] > 0.5]
        on_top = co[corner_vert, 2] > 0.5
        assert len(top) and np.ptp(uv[on_top, 1]) < 1e-6
