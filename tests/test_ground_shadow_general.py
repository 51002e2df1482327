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


def _per_caster_layout(bpy, scene):
    """The layout before issue 17: one mesh object per caster ("<caster> Shadow"),
    written from addon.core.ground_shadow as the operator used to."""
    from addon import mesh_write, scene_read
    from addon.core.ground_shadow import ground_shadow
    from addon.core.polygon2d import convex_hull
    from addon.operators.ground_shadow import SHADOW_COLLECTION, SHADOW_KIND, ground_inputs, scene_lift
    context = bpy.context
    light_obj, ground, casters, problem = ground_inputs(context)
    assert not problem
    depsgraph = context.evaluated_depsgraph_get()
    light = scene_read.light_of(light_obj, depsgraph)
    plane, points = scene_read.ground_plane(ground, depsgraph)
    hull = convex_hull(plane.to_2d(points))
    lift = scene_lift(scene, depsgraph, scene.umbra.shadow_offset)
    collection = mesh_write.output_collection(scene, SHADOW_COLLECTION)
    for caster in casters:
        v, f, e = scene_read.world_mesh(caster, depsgraph)
        shadow = ground_shadow(v, f, plane, light, face_edges=e, lift=lift,
                               horizon_limit_deg=np.degrees(scene.umbra.horizon_limit), ground_hull=hull)
        if shadow.mode != "empty":
            data = mesh_write.polygon_mesh(f"{caster.name} Shadow", shadow.mesh)
            mesh_write.link_output(collection, f"{caster.name} Shadow", data, SHADOW_KIND, caster.name)
    return len(casters)


@pytest.mark.parametrize("light_kind", ["SUN", "POINT"])
def test_the_joined_layouts_mask_is_the_per_caster_layouts_and_agrees_with_cycles(bpy_module, scene, light_kind):
    bpy = bpy_module
    from addon.masks import ground_plane_mask
    ground = sb.plane(scene, "Ground", 16.0)
    bpy.ops.mesh.primitive_monkey_add(size=1.2, location=(0.0, 0.0, 1.6), rotation=(0.3, 0.2, 0.8))
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(-3.0, 2.0, 0.4), rotation=(0.2, 0.4, 0.1))
    bpy.ops.mesh.primitive_torus_add(location=(2.5, 1.5, 1.2), major_radius=0.8, minor_radius=0.25)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.6, location=(1.5, -2.5, 0.3))  # sunk into the ground
    bpy.ops.mesh.primitive_plane_add(size=1.5, location=(-2.5, -2.5, 1.5), rotation=(0.6, 0.0, 0.0))
    for obj in scene.objects:
        obj.select_set(False)
    light = sb.sun(scene, "Sun", 52.0, 200.0) if light_kind == "SUN" else \
        sb.point_light(scene, "Lamp", (1.0, -0.5, 7.0))
    size = (160, 160)
    sb.camera(scene, (0.0, -11.0, 13.0), (0.0, 0.0, 0.0), lens=30, size=size)
    assert _per_caster_layout(bpy, scene) == 5
    old = ground_plane_mask(scene, bpy.context.evaluated_depsgraph_get(), size)[0]
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    shadows = [o for o in bpy.data.objects if o.get("umbra_kind") == "ground_shadow"]
    assert [o.name for o in shadows] == ["Umbra Shadows"]  # the old layout went with the run
    names = list(shadows[0].data["umbra_sources"])
    tagged = np.empty(len(shadows[0].data.polygons), dtype=np.int32)
    shadows[0].data.attributes["umbra_source"].data.foreach_get("value", tagged)
    assert sorted({names[i] for i in tagged}) == ["Cube", "Plane", "Sphere", "Suzanne", "Torus"]
    new = ground_plane_mask(scene, bpy.context.evaluated_depsgraph_get(), size)[0]
    assert old.sum() > 200 and np.array_equal(new, old)
    scores = _ground_agreement(bpy, scene, ground, light, size)
    assert scores["iou"] >= 0.97
