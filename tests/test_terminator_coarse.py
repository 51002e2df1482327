"""Coarse smooth meshes near their terminator, against Cycles: where Cycles lifts the
shadow ray (addon.core.terminator), the volumes and the scan-line method must ask the
same question from the same point."""
import pytest

from pipeline import scene_build as sb

METHODS = ("shadow_volume", "scanline")


def _against_cycles(bpy, scene, light, size):
    from addon.core.metrics import compare_masks
    from pipeline.bench import reference_and_one_render
    from pipeline.methods import METHODS as RUN
    reference, _ = reference_and_one_render(scene, light, size)
    out = {}
    for method in METHODS:
        got = RUN[method](bpy.context, size).shadow
        wrong = int(((got ^ reference.shadow) & reference.domain).sum())
        out[method] = (compare_masks(got, reference.shadow, reference.domain)["iou"], wrong)
    assert (reference.shadow & reference.domain).sum() > 100  # a shadow to get right
    return out


def test_a_face_turned_far_from_the_light_is_lit_where_its_smooth_normals_say(bpy_module):
    # A smooth octahedron leans its corner normals 55 degrees off its faces, so a face
    # turned 132 degrees from the sun is still lit near its corner that faces the sun,
    # and Cycles lifts the shadow ray there.  The masks used to assume no smooth mesh
    # leans its normals past 60 degrees and left that corner in the face's own shadow.
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 8.0)
    sb.uv_sphere(scene, "Ball", 4, 2, 1.0, (0, 0, 1.5))
    sun = sb.sun(scene, "Sun", 50.0, -10.0)
    size = (96, 96)
    sb.camera(scene, (0, -9, 5), (0, 0, 1.2), size=size, lens=200.0)
    for method, (iou, wrong) in _against_cycles(bpy_module, scene, sun, size).items():
        assert iou >= 0.995 and wrong <= 2, (method, iou, wrong)


def test_a_lifted_shadow_ray_meets_the_neighbours_too(bpy_module):
    # 200 small smooth octahedra packed close: a lifted point can lie in a neighbour's
    # shadow while its surface point does not (or the other way round).  Cycles starts the
    # whole shadow ray at the lifted point; the masks used to test only the point's own
    # object from there (IoU 0.988 here, 11 pixels wrong) and the neighbours from the
    # surface.
    from pipeline.bench_scale import build_scene
    size = (128, 128)
    scene, sun = build_scene("objects", 8 * 200, 200, size[0], "SUN")
    for method, (iou, wrong) in _against_cycles(bpy_module, scene, sun, size).items():
        assert iou >= 0.995 and wrong <= 3, (method, iou, wrong)


@pytest.mark.parametrize("elevation", [50.0, 70.0])
def test_flat_shading_keeps_the_band_empty(bpy_module, elevation):
    # Flat-shaded faces have nothing to lift: their pixels keep the count's answer, and
    # it matches Cycles.
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 8.0)
    ball = sb.uv_sphere(scene, "Ball", 4, 2, 1.0, (0, 0, 1.5))
    for polygon in ball.data.polygons:
        polygon.use_smooth = False
    sun = sb.sun(scene, "Sun", elevation, -10.0)
    size = (96, 96)
    sb.camera(scene, (0, -9, 5), (0, 0, 1.2), size=size, lens=120.0)
    from pipeline.methods import METHODS as RUN
    run = RUN["shadow_volume"](bpy_module.context, size)
    assert run.params["terminator_points"] == 0
    for method, (iou, wrong) in _against_cycles(bpy_module, scene, sun, size).items():
        assert iou >= 0.995, (method, iou, wrong)
