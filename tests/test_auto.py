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
    # A few views: volumes per view cost less than cutting the database.  Many views of
    # a caster that volumes cannot count (an edge of three faces) and a smooth one (no
    # map): the database, cut once, costs less than the scan-line rows of every view (at
    # 512 x 512; the compiled rows cost less per view at a quarter of the pixels).
    # (Measured on today's database, its view costs no less than a volume count, so the
    # volumes, built once too, keep the views where they can count.)
    # (A smooth caster: no map, which on 900 flat triangles may be as quick.)
    assert choose_method(SceneFacts(closed=True, manifold=True, triangles=900, views=3,
                                    smooth_casters=1)).method == "shadow_volume"
    many = choose_method(SceneFacts(closed=True, manifold=False, triangles=900, views=100, smooth_casters=1,
                                    pixels=512 * 512))
    assert many.method == "polygon_db" and "100 views" in many.why
    assert choose_method(SceneFacts(closed=True, manifold=False, triangles=900, views=1,
                                    smooth_casters=1)).method == "scanline"
    # Open casters cut the database slowly: the same views go to the volumes.
    assert choose_method(SceneFacts(closed=False, manifold=True, triangles=900, views=100,
                                    smooth_casters=1)).method == "shadow_volume"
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
    # The volumes are built once for every view; each view adds its count.
    one_view = volume_seconds(SceneFacts(triangles=1000, probe_seconds=0.01))
    assert one_view < volume_seconds(SceneFacts(triangles=1000, views=3, probe_seconds=0.01)) < 3 * one_view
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


def test_estimates_are_counted_in_the_speed_probe_of_the_moment():
    # Seconds fitted once hold only at the load they were fitted at: every estimate is a
    # cost in probes times the probe timed when the choice is made, so a machine twice as
    # slow (or twice as loaded) doubles every estimate and leaves the choice alone.
    from addon.core import auto
    facts = dict(closed=True, manifold=True, triangles=20_000, pixels=256 * 256, receiver_pixels=300,
                 thinnest=1.0, light_extent=10.0)
    fast = choose_method(SceneFacts(probe_seconds=0.01, **facts))
    slow = choose_method(SceneFacts(probe_seconds=0.02, **facts))
    assert fast.method == slow.method and set(fast.estimates) == set(slow.estimates) >= {"shadow_volume", "scanline"}
    for method, seconds in fast.estimates.items():
        assert slow.estimates[method] == pytest.approx(2 * seconds)
    assert "probe 10 ms" in fast.why
    for method in ("shadow_volume", "scanline", "polygon_db", "ground_plane", "shadow_map"):
        assert auto.method_seconds(method, SceneFacts(probe_seconds=0.02, **facts)) == pytest.approx(
            2 * auto.method_seconds(method, SceneFacts(probe_seconds=0.01, **facts)))
    # The ground plane's choice says its estimate too.
    ground = choose_method(SceneFacts(ground_only=True, convex=True, separate=True, closed=True, manifold=True,
                                      triangles=900, probe_seconds=0.01))
    assert ground.method == "ground_plane" and ground.estimates["ground_plane"] > 0
    # A point light's cube map holds six faces of half the resolution.
    cube = SceneFacts(cube_map=True, probe_seconds=0.01, **facts)
    assert auto.map_texels(cube, 2048) == 6 * 1024 ** 2 and auto.map_texels(SceneFacts(), 2048) == 2048 ** 2


def test_the_speed_probe_is_timed_and_kept_a_while():
    from addon.core import machine_speed
    first = machine_speed.probe_seconds(fresh=True)
    assert 0 < first < 5.0
    assert machine_speed.probe_seconds() == first  # reused within PROBE_LIFE
    # Unset, the facts' probe is timed when the choice is made.
    choice = choose_method(SceneFacts(closed=True, manifold=True, triangles=900))
    assert all(s > 0 for s in choice.estimates.values()) and "speed probe" in choice.why


def test_bench_scans_prints_every_estimate_beside_the_seconds_measured():
    from pipeline.bench import format_refit, format_scan_row, format_scan_table
    base = {"scene": "stone_point", "resolution": [256, 256], "triangles": 20482, "status": "ok",
            "seconds_build": 0.2, "seconds_mask": 0.3, "cycles_seconds": 0.5, "ratio": 1.0, "iou": 1.0,
            "probe_seconds": 0.02}
    rows = [dict(base, method="shadow_volume", estimate_seconds=1.0),
            dict(base, method="shadow_volume", estimate_seconds=0.2, scene="bunny_sun"),
            dict(base, method="scanline", estimate_seconds=None)]
    assert "est/ours" in format_scan_table([]) and "probe ms" in format_scan_table([])
    line = format_scan_row(rows[0])
    assert "1.000" in line and "2.00" in line and "20.0" in line
    assert format_scan_row(rows[2]).count(" - ") >= 1
    refit = format_refit(rows)
    volume = next(l for l in refit.splitlines() if "shadow_volume" in l)
    assert "rows   2" in volume and "median   1.20" in volume and "within 0.5-2.0: 50%" in volume
    assert "scanline" not in refit.split("\n", 1)[1]
