"""Ground-plane shadows on scenes unlike the built-in ones, checked against Cycles on the
ground's own pixels (the only place this method claims to be right)."""
import math

import numpy as np
import pytest

from pipeline import scene_build as sb


def _ground_agreement(bpy, scene, ground, light, size):
    from addon.camera_view import camera_raster
    from addon.core.metrics import compare_masks
    from addon.scene_read import render_meshes
    from pipeline.methods import ground_plane
    from pipeline.reference import render_visibility
    reference = render_visibility(scene, light, size)
    run = ground_plane(bpy.context, size)
    assert run.status == "ok", run.reason
    objects = render_meshes(scene)
    _, owner = camera_raster(scene, bpy.context.evaluated_depsgraph_get(), objects, size)
    on_ground = owner == objects.index(ground)
    domain = reference.domain & on_ground
    assert np.count_nonzero(reference.shadow & domain) > 30
    return compare_masks(run.shadow, reference.shadow, domain)


@pytest.mark.parametrize("light_kind", ["SUN", "POINT"])
def test_open_sunk_scaled_and_rotated_casters_on_a_tilted_ground(bpy_module, scene, light_kind):
    bpy = bpy_module
    ground = sb.plane(scene, "Ground", 16.0)
    ground.rotation_euler = (0.06, -0.1, 0.4)
    bpy.ops.mesh.primitive_monkey_add(size=1.4, location=(0.0, 0.0, 1.8), rotation=(0.3, 0.2, 0.8))
    bpy.ops.mesh.primitive_cube_add(size=1.4, location=(-3.0, 2.0, 0.2), rotation=(0.2, 0.4, 0.1))
    bpy.ops.object.modifier_add(type='BEVEL')
    bpy.ops.mesh.primitive_cylinder_add(vertices=20, radius=0.4, depth=2.0, location=(3.0, -2.0, 1.6))
    bpy.context.active_object.scale = (1.0, 2.0, -0.7)  # mirrored: faces turned inside out
    bpy.ops.mesh.primitive_plane_add(size=1.5, location=(-2.5, -2.5, 1.5), rotation=(0.6, 0.0, 0.0))
    for obj in scene.objects:
        obj.select_set(False)
    if light_kind == "SUN":
        light = sb.sun(scene, "Sun", 52.0, 200.0)
    else:
        light = sb.point_light(scene, "Lamp", (1.0, -0.5, 7.0))
    sb.camera(scene, (0.0, -11.0, 13.0), (0.0, 0.0, 0.0), lens=30, size=(160, 160))
    scores = _ground_agreement(bpy, scene, ground, light, (160, 160))
    assert scores["iou"] >= 0.97
    assert scores["max_edge_distance_px"] <= 1.5


def test_spot_light_is_a_point_light(bpy_module, scene):
    bpy = bpy_module
    ground = sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 24, 12, 0.8, (0.5, 0.0, 1.5))
    data = bpy.data.lights.new("Spot", 'SPOT')
    data.spot_size = math.radians(120)
    data.energy = 2000
    data.shadow_soft_size = 0.0
    spot = bpy.data.objects.new("Spot", data)
    spot.location = (-1.0, 0.5, 5.0)
    scene.collection.objects.link(spot)
    sb.camera(scene, (0.0, -7.0, 8.0), (0.0, 0.0, 0.0), lens=35, size=(96, 96))
    scores = _ground_agreement(bpy, scene, ground, spot, (96, 96))
    assert scores["iou"] >= 0.97
