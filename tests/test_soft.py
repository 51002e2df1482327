"""Soft shadows: light samples, averaged masks, umbra and penumbra, against Cycles."""
import math

import numpy as np
import pytest

from addon.core.geometry import Light
from addon.core.soft import (average_visibility, disc_samples, light_samples, penumbra_width,
                             umbra_and_penumbra)
from pipeline import scene_build as sb
from tests.helpers import saved_blend


def test_disc_samples_cover_the_disc_evenly():
    pts = disc_samples(64)
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) <= 1.0)
    # Equal area per sample: a quarter of them within half the radius.
    assert abs(np.sum(np.hypot(pts[:, 0], pts[:, 1]) < 0.5) - 16) <= 1
    assert abs(pts.mean(axis=0)).max() < 0.05


def test_sun_samples_fill_its_cone_and_lamp_samples_its_disc():
    sun = Light.sun((0.0, 0.3, 1.0))
    angle = math.radians(10)
    dirs = np.array([s.vector for s in light_samples(sun, angle, 32)])
    cos = dirs @ sun.vector
    assert np.all(np.degrees(np.arccos(np.clip(cos, -1, 1))) <= 5.0 + 1e-9)
    assert np.degrees(np.arccos(cos.min())) > 4.0
    lamp = Light.point((0.0, 0.0, 4.0))
    pos = np.array([s.vector for s in light_samples(lamp, 0.5, 32, towards=(0, 0, 0))])
    assert np.allclose(pos[:, 2], 4.0) and np.hypot(pos[:, 0], pos[:, 1]).max() <= 0.5 + 1e-12
    assert light_samples(sun, 0.0, 16) == [sun]


def test_visibility_and_penumbra_width():
    shadows = [np.zeros((4, 4), bool), np.ones((4, 4), bool)]
    assert np.allclose(average_visibility(shadows), 0.5)
    # Weighted: the lit sample carries three quarters of the light; nowhere lit counts 1.
    weights = np.stack([np.full((4, 4), 3.0), np.ones((4, 4))])
    weights[:, 0, 0] = 0.0
    v = average_visibility(shadows, weights)
    assert np.allclose(v[1:], 0.75) and v[0, 0] == 1.0
    # A ramp three pixels wide across a 20-pixel-high edge.
    v = np.tile(np.r_[np.zeros(5), [0.25, 0.5, 0.75], np.ones(5)], (20, 1))
    assert penumbra_width(v, np.ones_like(v, bool)) == pytest.approx(3.0)
    assert penumbra_width(np.round(v), np.ones_like(v, bool)) == 0.0


def test_umbra_and_penumbra_of_shifted_squares():
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    samples = [[square + [dx, 0]] for dx in (0.0, 0.5, 1.0)]
    umbra, penumbra = umbra_and_penumbra(samples)

    def area(pieces):
        return sum(abs(0.5 * np.cross(p[1:-1] - p[0], p[2:] - p[0]).sum()) for p in pieces)
    assert area(umbra) == pytest.approx(2.0)  # x in [1, 2]
    assert area(penumbra) == pytest.approx(4.0)  # x in [0, 3] less the umbra
    # Not convex (an L): the general path gives the same kind of answer.
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    umbra, penumbra = umbra_and_penumbra([[ell], [ell + [0.5, 0]]])
    assert area(umbra) == pytest.approx(2.0) and area(penumbra) == pytest.approx(2.0)


def _soft_scene(scene, size=(48, 48)):
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 1.5))
    sun = sb.sun(scene, "Sun", 60, 0)
    sun.data.angle = math.radians(15)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=size)
    return sun


def test_ground_penumbra_brackets_the_hard_shadow(bpy_module, scene):
    bpy = bpy_module
    sun = _soft_scene(scene)
    assert bpy.ops.umbra.ground_penumbra() == {'FINISHED'}
    parts = {o.name: sum(p.area for p in o.data.polygons) for o in bpy.data.collections["Umbra Penumbra"].objects}
    assert set(parts) == {"Ball Umbra", "Ball Penumbra"}
    sun.data.angle = 0.0
    assert bpy.ops.umbra.ground_shadow() == {'FINISHED'}
    hard = sum(p.area for p in bpy.data.objects["Umbra Shadows"].data.polygons)
    assert parts["Ball Umbra"] < hard < parts["Ball Umbra"] + parts["Ball Penumbra"]
    # A light without a size has no penumbra: the poll says why.
    assert not bpy.ops.umbra.ground_penumbra.poll()


def test_soft_mask_is_a_visibility_between_zero_and_one(bpy_module, scene):
    bpy = bpy_module
    _soft_scene(scene)
    scene.umbra.soft_shadows = True
    scene.umbra.soft_samples = 8
    assert bpy.ops.umbra.render_mask(method='SHADOW_VOLUME') == {'FINISHED'}
    image = bpy.data.images["Umbra Mask"]
    px = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(px)
    v = px.reshape(-1, 4)[:, 0]
    assert v.min() == 0.0 and v.max() == 1.0
    assert np.any((v > 0.05) & (v < 0.95))  # a penumbra
    # Eight samples, each weighted by its cosine to the surface: fewer than nine grey
    # levels would mean the samples were not all used.
    assert len(np.unique(np.round(v, 4))) > 9


def test_soft_comparison_against_cycles(bpy_module, tmp_path):
    bpy = bpy_module
    from pipeline.soft import soft_compare
    scene = sb.empty_scene()
    _soft_scene(scene, (40, 40))
    path = saved_blend(bpy, tmp_path, "soft")
    result = soft_compare(path, str(tmp_path / "out"), ["ground_plane", "shadow_volume"], [1, 8], None, 32,
                          log=lambda *_: None)
    rows = {(r["method"], r["samples"]): r for r in result["rows"]}
    # More light samples: closer to Cycles' soft shadow, and a penumbra where one sample has none.
    for method in ("ground_plane", "shadow_volume"):
        assert rows[(method, 8)]["mae"] < rows[(method, 1)]["mae"]
        assert rows[(method, 1)]["penumbra_width_px"] == 0.0 < rows[(method, 8)]["penumbra_width_px"]
    assert result["reference"]["penumbra_width_px"] > 0
    assert (tmp_path / "out" / "error_vs_samples.png").exists() and (tmp_path / "out" / "soft.json").exists()


def test_ball_samples_look_like_a_disc_from_every_side():
    from addon.core.soft import ball_samples
    pts = ball_samples(4000)
    assert np.linalg.norm(pts, axis=1).max() <= 1.0
    for axis in np.eye(3):
        # Seen along any axis, a quarter of the samples fall within half the radius.
        flat = pts - np.outer(pts @ axis, axis)
        assert abs(np.mean(np.linalg.norm(flat, axis=1) < 0.5) - 0.25) < 0.02
