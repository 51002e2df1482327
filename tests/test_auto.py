"""AUTO: the cheapest exact method for a scene, and why."""
import numpy as np
import pytest

from addon.core.auto import Choice, SceneFacts, choose_method, is_convex, map_resolution
from pipeline import scene_build as sb
from tests.helpers import ball_over_ground


def test_each_branch_of_the_choice():
    ground = SceneFacts(ground_only=True, convex=True, separate=True, closed=True, manifold=True, triangles=900)
    assert choose_method(ground).method == "ground_plane"
    # Casters that can shadow one another: not the ground plane.
    crowd = SceneFacts(ground_only=True, convex=True, separate=False, closed=True, manifold=True, triangles=900)
    assert choose_method(crowd).method == "shadow_volume"
    # A few views: volumes per view cost less than cutting the database; many views: not.
    assert choose_method(SceneFacts(closed=True, manifold=True, triangles=900, views=3)).method == "shadow_volume"
    many = choose_method(SceneFacts(closed=True, manifold=True, triangles=900, views=100))
    assert many.method == "polygon_db" and "100 views" in many.why
    # Open casters cut the database slowly: the same views go to the volumes.
    assert choose_method(SceneFacts(closed=False, manifold=True, triangles=900, views=100)).method \
        == "shadow_volume"
    open_manifold = choose_method(SceneFacts(manifold=True, triangles=900, thinnest=0.0))
    assert open_manifold.method == "shadow_volume" and "two faces" in open_manifold.why
    # An edge of three faces: volumes cannot count it, the scan-line method can; a map
    # is left out where a smooth caster has a terminator band.
    tangled = choose_method(SceneFacts(manifold=False, triangles=900, receiver_pixels=300, smooth_casters=1))
    assert tangled.method == "scanline" and "estimated" in tangled.why and "not shadow_map" in tangled.why
    # Nothing that makes a map inexact (flat, closed, thick casters) and fewer seconds
    # than the scan-line method: the map.
    flat = choose_method(SceneFacts(manifold=False, closed=True, triangles=900, receiver_pixels=300,
                                    thinnest=1.0, light_extent=10.0))
    assert flat.method == "shadow_map" and flat.params["resolution"] == 1024
    # Every method weighed has its estimate.
    assert set(tangled.estimates) == {"scanline", "polygon_db"} and all(s > 0 for s in tangled.estimates.values())
    huge = choose_method(SceneFacts(closed=True, manifold=True, triangles=2_000_000, receiver_pixels=100))
    assert huge.method == "shadow_map" and huge.params["resolution"] == 256
    assert all(isinstance(choose_method(f), Choice) and choose_method(f).why
               for f in (ground, crowd, SceneFacts()))


def test_a_scene_with_nothing_to_cast_a_shadow_says_so():
    choice = choose_method(SceneFacts(casters=0, ground_only=True))
    assert choice.method == "shadow_volume" and "nothing but the ground" in choice.why


def test_map_resolution_is_no_more_than_the_screen_and_the_target_ask():
    assert map_resolution(100) == 256
    assert map_resolution(256) == 512
    assert map_resolution(1000) == 2048
    assert map_resolution(1e6) == 4096
    # A looser target asks for fewer texels.
    assert map_resolution(1000, 0.97) == 1024 and map_resolution(1000, 0.9) == 512
    loose = choose_method(SceneFacts(manifold=False, triangles=900_000, receiver_pixels=1000, target_iou=0.95))
    assert loose.method == "shadow_map"
    assert loose.params["resolution"] == 512 and "0.95" in loose.why


def test_convexity():
    from pipeline.scene_build import uv_sphere_arrays
    v, f = uv_sphere_arrays(16, 8)
    assert is_convex(v, f)
    dented = v.copy()
    dented[0] *= 0.5  # push the north pole in
    assert not is_convex(dented, f)
    # The edge test, on a sphere too dense to test every vertex against every face.
    v, f = uv_sphere_arrays(96, 48)
    assert is_convex(v, f, exhaustive=1000)
    dented = v.copy()
    dented[0] *= 0.97
    assert not is_convex(dented, f, exhaustive=1000)
    assert not is_convex(v, f[1:], exhaustive=1000)  # not closed


@pytest.mark.parametrize("case, expected", [("one_ball", "ground_plane"), ("blender_ball", "ground_plane"), ("two_balls_in_line", "shadow_volume"),
                                            ("open_fan", "shadow_volume"), ("fin", "exact, not volumes")])
def test_facts_read_from_blender_lead_to_the_right_method(bpy_module, case, expected):
    bpy = bpy_module
    from addon.auto_facts import scene_facts
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 10.0)
    sb.sun(scene, "Sun", 60, 0)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=(64, 64))
    if case == "one_ball":
        sb.uv_sphere(scene, "Ball", 12, 6, 1.0, (0, 0, 1.5))
    elif case == "blender_ball":
        # Blender's own UV sphere: quads, in float32, that bend a hair when split.
        bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, location=(0, 0, 1.5))
    elif case == "two_balls_in_line":
        # The upper ball's shadow falls on the lower one: not ground-only.
        sb.uv_sphere(scene, "Low", 12, 6, 0.5, (0, 0, 1.0))
        sb.uv_sphere(scene, "High", 12, 6, 0.5, (1.5, 0, 3.6))
    elif case == "open_fan":
        sb.mesh_object(scene, "Fan", np.array([[0, 0, 1], [1, 0, 1.4], [1, 1, 1.0], [0, 1, 1.5]], float),
                       [[0, 1, 2], [0, 2, 3]])
    else:
        # Three triangles on one edge: no volume can count through that.
        sb.mesh_object(scene, "Fin", np.array([[0, 0, 1], [1, 0, 1], [0.5, 1, 1.5], [0.5, -1, 1.5],
                                               [0.5, 0, 2]], float), [[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    facts = scene_facts(scene, bpy.context.evaluated_depsgraph_get())
    if expected == "exact, not volumes":
        # Three faces on an edge: the scan-line method or the database, whichever is cheaper.
        assert choose_method(facts).method in ("scanline", "polygon_db")
    else:
        assert choose_method(facts).method == expected


def test_render_mask_auto_says_what_it_chose(bpy_module, scene):
    bpy = bpy_module
    ball_over_ground(scene, (48, 48), azimuth=0.0, ground=10.0)
    kept = scene.umbra.map_resolution
    assert bpy.ops.umbra.render_mask(method='AUTO') == {'FINISHED'}
    assert "Umbra Mask" in bpy.data.images
    assert scene.umbra.map_resolution == kept
    assert len(bpy.data.collections["Umbra Shadows"].objects) == 1  # the ground plane's shadow


def test_compare_auto_row_names_the_chosen_method(bpy_module, tmp_path):
    from pipeline.compare import compare
    results = compare("sphere_on_plane", str(tmp_path), ["auto"], resolution=(48, 48), log=lambda *_: None)
    row = results["methods"][0]
    assert row["method"] == "auto" and row["status"] == "ok"
    assert row["params"]["chosen"] == "ground_plane" and row["params"]["why"]
    assert row["iou"] >= 0.98


def test_what_makes_a_map_inexact_leaves_it_out():
    from addon.core.auto import estimates, map_trouble
    smooth = SceneFacts(closed=True, manifold=True, triangles=70_000, smooth_casters=1, smooth_self_shadowing=1,
                        thinnest=0.5, light_extent=4.0)
    assert "shadow themselves" in map_trouble(smooth, 2048)
    options, excluded = estimates(smooth)
    assert "shadow_map" not in options and "terminator" in excluded["shadow_map"]
    assert "terminator" in map_trouble(SceneFacts(smooth_casters=2), 2048)
    # A caster under two texels thick, and an open sheet, slip between a map's texels.
    assert "slips" in map_trouble(SceneFacts(thinnest=0.003, light_extent=4.0), 2048)
    assert "slips" in map_trouble(SceneFacts(thinnest=0.0, light_extent=4.0), 2048)
    assert map_trouble(SceneFacts(thinnest=0.01, light_extent=4.0), 2048) == ""


def test_estimates_grow_with_triangles_pixels_and_views():
    from addon.core.auto import database_seconds, map_seconds, scanline_seconds, volume_seconds
    small, big = SceneFacts(triangles=1000, pixels=128 * 128), SceneFacts(triangles=70_000, pixels=512 * 512)
    for cost in (volume_seconds, scanline_seconds, database_seconds, lambda f: map_seconds(f, 2048)):
        assert 0 < cost(small) < cost(big)
    assert volume_seconds(SceneFacts(triangles=1000, views=3)) == pytest.approx(3 * volume_seconds(
        SceneFacts(triangles=1000)))
    # The database is cut once: more views add only their rasters.
    one, ten = database_seconds(SceneFacts(triangles=1000, closed=True)), \
        database_seconds(SceneFacts(triangles=1000, closed=True, views=10))
    assert one < ten < 10 * one


@pytest.mark.parametrize("name, kw", [("suzanne_tilted", {"levels": 3}), ("bunny_sun", {"decimate": 0.08})],
                         ids=["suzanne", "bunny"])
def test_auto_on_a_self_shadowing_scan_reaches_the_target(bpy_module, tmp_path, name, kw):
    # On a smooth mesh that shadows itself AUTO takes an exact count (not a map, whose
    # terminator band misses), and that count reaches IoU 0.99 against Cycles.
    from addon.auto_facts import scene_facts
    from pipeline import scan_meshes
    from pipeline.compare import compare
    scene = scan_meshes.build(name, (112, 112), **kw)
    if scene is None:
        pytest.skip(f"the model of '{name}' is not in {scan_meshes.MODELS}")
    facts = scene_facts(scene, bpy_module.context.evaluated_depsgraph_get())
    assert facts.smooth_self_shadowing >= 1
    for obj in scene.objects:
        obj.select_set(False)
    path = str(tmp_path / f"{name}.blend")
    bpy_module.ops.wm.save_as_mainfile(filepath=path)
    row = compare(path, str(tmp_path / "out"), ["auto"], log=lambda *_: None)["methods"][0]
    assert row["status"] == "ok" and row["params"]["chosen"] in ("shadow_volume", "scanline"), row
    assert "not shadow_map" in row["params"]["why"]
    assert row["iou"] >= 0.99, row
