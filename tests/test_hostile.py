"""Hostile but realistic input (issue 16): each case ends in a correct mask against
Cycles or a clear refusal that names the object, never a traceback or a silent wrong
answer.  Low resolutions keep the module fast."""
import numpy as np
import pytest

from pipeline import scene_build as sb
from tests.helpers import cube_arrays

ALL = ["ground_plane", "shadow_volume", "shadow_map", "scanline", "auto"]


def _compare(bpy, scene, tmp_path, name, methods=ALL):
    from pipeline.compare import compare
    for obj in scene.objects:
        obj.select_set(False)
    path = str(tmp_path / f"{name}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    results = compare(path, str(tmp_path / f"out_{name}"), list(methods), log=lambda *_: None)
    return {r["method"]: r for r in results["methods"]}


def _ball_scene(scene, size=(64, 64)):
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sb.sun(scene, "Sun", 50, 30)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=size)


# -- 1 and 2: NaN / inf coordinates and zero scale, refused where the scene is read ------

def _poison(bpy, scene, how):
    ball = bpy.data.objects["Ball"]
    if how == "nan":
        ball.data.vertices[3].co = (float("nan"), 0.0, 0.0)
    elif how == "inf":
        ball.data.vertices[3].co = (float("inf"), 0.0, 1.0)
    else:
        ball.scale = (1.0, 0.0, 1.0)
    bpy.context.view_layer.update()
    return ball


@pytest.mark.parametrize("how", ["nan", "inf", "zero_scale"])
def test_every_operator_refuses_bad_coordinates_by_name(bpy_module, scene, how):
    bpy = bpy_module
    _ball_scene(scene, (32, 32))
    _poison(bpy, scene, how)
    for op in ("ground_shadow", "shadow_volume", "shadow_map", "scanline_render", "polygon_db"):
        # The poll never raises; where it reads the geometry it refuses with the message.
        getattr(bpy.ops.umbra, op).poll()
        with pytest.raises(RuntimeError, match="'Ball'") as err:
            getattr(bpy.ops.umbra, op)()
        assert "poll() failed" not in str(err.value) and "LinAlgError" not in str(err.value)
    for method in ("AUTO", "SHADOW_VOLUME", "GROUND_PLANE"):
        with pytest.raises(RuntimeError, match="'Ball'") as err:
            bpy.ops.umbra.render_mask(method=method)
        assert "bpy.ops" not in str(err.value)
    # Nothing of the user's was added.
    assert not [o for o in scene.objects if "umbra_kind" in o.keys()]


def test_ground_poll_does_not_raise_on_nan(bpy_module, scene):
    bpy = bpy_module
    _ball_scene(scene, (32, 32))
    ground = bpy.data.objects["Ground"]
    ground.data.vertices[0].co = (float("nan"), 0.0, 0.0)
    bpy.context.view_layer.update()
    assert bpy.ops.umbra.ground_shadow.poll() is False  # not a traceback
    with pytest.raises(RuntimeError, match="'Ground'.*NaN"):
        bpy.ops.umbra.ground_shadow()


@pytest.mark.parametrize("how", ["nan", "zero_scale"])
def test_bake_uv_refuses_instead_of_writing_nan(bpy_module, scene, how):
    bpy = bpy_module
    _ball_scene(scene, (32, 32))
    ball = _poison(bpy, scene, how)
    ball.select_set(True)
    bpy.context.view_layer.objects.active = ball
    for s_map in ("PLANE", "SPHERE"):
        with pytest.raises(RuntimeError, match="'Ball'"):
            bpy.ops.umbra.bake_uv(s_map=s_map, o_map='NORMAL')
    assert not [l for l in ball.data.uv_layers if l.name.startswith("Umbra")]


def test_bake_uv_refuses_a_flat_surface_object(bpy_module, scene):
    bpy = bpy_module
    _ball_scene(scene, (32, 32))
    empty = bpy.data.objects.new("Frame", None)
    scene.collection.objects.link(empty)
    empty.scale = (1.0, 1.0, 0.0)
    ball = bpy.data.objects["Ball"]
    ball.select_set(True)
    bpy.context.view_layer.objects.active = ball
    bpy.context.view_layer.update()
    with pytest.raises(RuntimeError, match="'Frame'.*zero scale"):
        bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map='NORMAL', surface='OBJECT', surface_object="Frame")


def test_core_never_emits_nan_or_linalg_errors():
    from addon.core.errors import UmbraError
    from addon.core.geometry import fit_plane, flat_plane
    from addon.core.shadow_volume import box_normals
    from addon.core.texture_map import Surface, o_map
    bad = np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0], [1, 1, np.inf]], float)
    for f in (flat_plane, fit_plane):
        with pytest.raises(UmbraError):
            f(bad)
    boxes = np.stack([np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 0)], float),
                      np.full((8, 3), np.nan)])
    normals = box_normals(boxes)
    assert np.all(np.isfinite(normals)) and len(normals) == 1
    flat = np.diag([1.0, 1.0, 0.0, 1.0])
    points = np.array([[0.5, 0.2, 0.1]])
    with pytest.raises(UmbraError, match="zero scale"):
        o_map("NORMAL", Surface("SPHERE", flat), points, np.array([[0, 0, 1.0]]), np.zeros(3))
    with pytest.raises(UmbraError):
        o_map("NORMAL", Surface("SPHERE", np.eye(4)), points * np.nan, np.array([[0, 0, 1.0]]), np.zeros(3))


# -- 3: no mesh at all -------------------------------------------------------------------

def test_scanline_render_without_a_mesh_says_so(bpy_module, scene):
    bpy = bpy_module
    sb.sun(scene, "Sun", 50, 30)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=(32, 32))
    with pytest.raises(RuntimeError, match="no mesh") as err:
        bpy.ops.umbra.scanline_render()
    assert "IndexError" not in str(err.value)
    with pytest.raises(RuntimeError, match="no mesh") as err:
        bpy.ops.umbra.render_mask(method='SCANLINE')
    assert "bpy.ops.umbra" not in str(err.value)


# -- 4, 5, 7: lights and cameras inside or on casters -----------------------------------

def test_point_light_inside_a_closed_caster(bpy_module, scene, tmp_path):
    """Everything outside the caster is in shadow: volumes (the caster turned inside
    out), map and scan-line match Cycles; the ground plane refuses; AUTO avoids it."""
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sb.point_light(scene, "Lamp", (0.1, 0.1, 1.6))
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=(64, 64))
    rows = _compare(bpy, scene, tmp_path, "light_inside")
    for m in ("shadow_volume", "shadow_map", "scanline", "auto"):
        assert rows[m]["status"] == "ok" and rows[m]["iou"] >= 0.99, rows[m]
    assert rows["auto"]["params"]["chosen"] != "ground_plane"
    assert rows["ground_plane"]["status"] == "failed" and "inside" in rows["ground_plane"]["reason"]


def test_point_light_on_a_casters_vertex_is_refused_by_every_method(bpy_module, scene, tmp_path):
    """Cycles shadows the whole scene (every shadow ray ends on the caster): each method,
    AUTO included, refuses with the caster's name instead of a wrong mask."""
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    v, f = cube_arrays(1.0, (0, 0, 1.5))
    sb.mesh_object(scene, "Box", v, f)
    sb.point_light(scene, "Lamp", tuple(v[7]))
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=(48, 48))
    rows = _compare(bpy, scene, tmp_path, "light_on", ALL + ["polygon_db"])
    for m, row in rows.items():
        assert row["status"] == "failed" and "'Box'" in row["reason"] and "surface" in row["reason"], row


def test_camera_inside_a_caster(bpy_module, scene, tmp_path):
    """Volumes match Cycles from inside; the methods that cannot draw from there refuse
    with the mesh's name; AUTO picks one that is right."""
    bpy = bpy_module
    sb.plane(scene, "Ground", 10.0)
    v, f = cube_arrays(3.0, (0, -4, 1.5))
    sb.mesh_object(scene, "Box", v, f)
    sb.sun(scene, "Sun", 50, 30)
    sb.camera(scene, (0.3, -4.3, 1.6), (0, 0, 0.5), size=(48, 48))
    rows = _compare(bpy, scene, tmp_path, "camera_inside")
    for m in ("shadow_volume", "auto"):
        assert rows[m]["status"] == "ok" and rows[m]["iou"] >= 0.99, rows[m]
    for m in ("ground_plane", "shadow_map", "scanline"):
        assert rows[m]["status"] == "failed" and "'Box'" in rows[m]["reason"], rows[m]


def test_auto_never_picks_a_refusing_method():
    from addon.core.auto import SceneFacts, choose_method
    from addon.core.errors import UmbraError
    easy = dict(planes=1, casters=1, ground_only=True, convex=True, separate=True, closed=True, manifold=True,
                triangles=500)
    assert choose_method(SceneFacts(**easy)).method == "ground_plane"
    assert choose_method(SceneFacts(**easy, light_inside=True)).method == "shadow_volume"
    assert choose_method(SceneFacts(**easy, camera_inside=True)).method == "shadow_volume"
    big = dict(easy, manifold=False, triangles=100_000)
    assert choose_method(SceneFacts(**big, light_inside=True)).method == "scanline"
    with pytest.raises(UmbraError, match="camera"):
        choose_method(SceneFacts(**big, camera_inside=True))
    with pytest.raises(UmbraError, match="surface"):
        choose_method(SceneFacts(**easy, light_on="The light 'L' lies on the surface of 'B'"))


def test_winding_number_and_surface_distance():
    from addon.core.geometry import surface_distance, winding_number
    v, f = cube_arrays(2.0)
    assert winding_number(v, f, [0.3, -0.2, 0.1]) == pytest.approx(1.0)
    assert winding_number(v, f, [3, 0, 0]) == pytest.approx(0.0, abs=1e-12)
    assert surface_distance(v, f, v[5]) == pytest.approx(0.0, abs=1e-12)
    assert surface_distance(v, f, [0, 0, 3]) == pytest.approx(2.0)
    assert surface_distance(v, f, [0.2, 0.1, 0]) == pytest.approx(0.8)


# -- 11: an empty reference ----------------------------------------------------------------

def test_compare_refuses_an_empty_reference(bpy_module, scene, tmp_path):
    bpy = bpy_module
    from addon.core.errors import EmptyReferenceError
    _ball_scene(scene, (32, 32))
    for obj in scene.objects:
        if obj.type == 'MESH':
            obj.hide_render = True  # what a saved polygon database does to its receivers
    with pytest.raises(EmptyReferenceError, match="empty"):
        _compare(bpy, scene, tmp_path, "empty_reference", ["shadow_volume"])


# -- 18: messages ---------------------------------------------------------------------------

def test_texture_material_names_the_missing_layer(bpy_module, scene):
    bpy = bpy_module
    _ball_scene(scene, (32, 32))
    ball = bpy.data.objects["Ball"]
    ball.select_set(True)
    bpy.context.view_layer.objects.active = ball
    bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map='NORMAL')
    with pytest.raises(RuntimeError, match="no UV layer 'Nope'.*'Umbra SPHERE NORMAL'"):
        bpy.ops.umbra.texture_material(layer="Nope")
    assert len(ball.data.materials) == 0


def test_render_mask_passes_on_the_builds_own_words(bpy_module, scene):
    bpy = bpy_module
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sb.sun(scene, "Sun", 50, 30)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=(32, 32))
    # No ground: the ground-plane build cannot run, and says why in its own words.
    with pytest.raises(RuntimeError) as err:
        bpy.ops.umbra.render_mask(method='GROUND_PLANE')
    assert "poll()" not in str(err.value) and "bpy.ops" not in str(err.value)
    assert "ground" in str(err.value).lower()


# -- 15: umbra and penumbra, linear in samples (timed by `pipeline bench --penumbra`) --------

def test_star_shaped_penumbra_matches_the_general_cut():
    """The convex path (star-shaped union about the umbra) gives the pieces' areas and
    coverage of the general path, which splits every sample by all earlier ones."""
    from addon.core.polygon2d import points_in_polygon, signed_area
    from addon.core.soft import umbra_and_penumbra
    rng = np.random.default_rng(7)
    t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    shadows = [np.column_stack([o[0] + np.cos(t), o[1] + 0.6 * np.sin(t)]) for o in rng.uniform(-0.3, 0.3, (12, 2))]
    umbra, penumbra = umbra_and_penumbra([[s] for s in shadows])
    # Each sample cut in two halves: no longer one convex polygon, so the general path.
    halves = [[s[:11], np.vstack([s[10:], s[:1]])] for s in shadows]
    umbra_ref, penumbra_ref = umbra_and_penumbra(halves)

    def area(pieces):
        return sum(signed_area(p) for p in pieces)
    assert area(umbra) == pytest.approx(area(umbra_ref), rel=1e-9)
    assert area(penumbra) == pytest.approx(area(penumbra_ref), rel=1e-9)
    assert all(signed_area(p) > 0 for p in penumbra)
    points = rng.uniform(-1.6, 1.6, (4000, 2))
    inside = np.array([points_in_polygon(points, s) for s in shadows])

    def cover(pieces):
        hits = np.zeros(len(points), int)
        for p in pieces:
            hits += points_in_polygon(points, p)
        return hits
    assert cover(penumbra).max() <= 1  # disjoint
    assert np.array_equal(cover(penumbra) == 1, inside.any(axis=0) & ~inside.all(axis=0))
    assert np.array_equal(cover(umbra) == 1, inside.all(axis=0))


@pytest.mark.parametrize("how", ["nan", "zero_scale"])
def test_compare_refuses_an_unreadable_scene_before_its_reference(bpy_module, scene, tmp_path, how):
    bpy = bpy_module
    from addon.core.errors import DegenerateInputError
    from pipeline.compare import compare
    _ball_scene(scene, (32, 32))
    _poison(bpy, scene, how)
    path = str(tmp_path / "bad.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    with pytest.raises(DegenerateInputError, match="'Ball'"):
        compare(path, str(tmp_path / "out"), ["ground_plane", "auto"], log=lambda *_: None)
    assert not (tmp_path / "out" / "reference.png").exists()
