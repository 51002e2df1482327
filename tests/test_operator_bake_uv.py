"""``umbra.bake_uv`` and ``umbra.texture_material`` inside Blender, and the baked layer
against Cycles' own sphere projection."""
import os
import tempfile

import numpy as np
import pytest

from pipeline import scene_build as sb


def _uv(obj, name):
    layer = obj.data.uv_layers[name]
    uv = np.empty(len(layer.data) * 2)
    layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)


def _ball(bpy, scene, segments=32):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=segments // 2, location=(0.3, 0.2, 0.5))
    ball = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    return ball


def test_bake_writes_and_replaces_the_named_layer(bpy_module, scene):
    bpy = bpy_module
    ball = _ball(bpy, scene)
    before = np.array([v.co[:] for v in ball.data.vertices])
    assert bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map='NORMAL') == {'FINISHED'}
    assert bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map='NORMAL') == {'FINISHED'}
    names = [l.name for l in ball.data.uv_layers]
    assert names.count("Umbra SPHERE NORMAL") == 1
    uv = _uv(ball, "Umbra SPHERE NORMAL")
    assert np.all(np.isfinite(uv)) and uv[:, 1].min() >= 0 and uv[:, 1].max() <= 1
    np.testing.assert_array_equal(np.array([v.co[:] for v in ball.data.vertices]), before)


def test_reflection_needs_and_names_the_camera(bpy_module, scene):
    bpy = bpy_module
    _ball(bpy, scene)
    with pytest.raises(RuntimeError, match="scene camera"):
        bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map='REFLECTION', surface='INFINITE')
    sb.camera(scene, (0, -6, 1), (0, 0, 0))
    assert bpy.ops.umbra.bake_uv(s_map='SPHERE', o_map='REFLECTION', surface='INFINITE') == {'FINISHED'}


def test_object_surface_must_exist_and_blenders_layer_limit_is_explained(bpy_module, scene):
    bpy = bpy_module
    ball = _ball(bpy, scene)
    with pytest.raises(RuntimeError, match="No object named"):
        bpy.ops.umbra.bake_uv(surface='OBJECT', surface_object="Nope")
    while len(ball.data.uv_layers) < 8:
        ball.data.uv_layers.new(name=f"extra {len(ball.data.uv_layers)}")
    with pytest.raises(RuntimeError, match="limit"):
        bpy.ops.umbra.bake_uv(s_map='BOX', o_map='CENTROID')


def test_texture_material_shows_an_image_through_the_layer(bpy_module, scene):
    bpy = bpy_module
    ball = _ball(bpy, scene)
    with pytest.raises(RuntimeError, match="Bake UV first"):
        bpy.ops.umbra.texture_material()
    bpy.ops.umbra.bake_uv(s_map='CYLINDER', o_map='CENTROID')
    assert bpy.ops.umbra.texture_material() == {'FINISHED'}
    mat = ball.data.materials[0]
    uvmap = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeUVMap"][0]
    tex = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeTexImage"][0]
    assert uvmap.uv_map == "Umbra CYLINDER CENTROID" and tex.image.name == "Umbra UV Grid"


@pytest.mark.parametrize("s_map, o_map, projection, shape", [
    ("SPHERE", "CENTROID", "SPHERE", "ball"),
    ("SPHERE", "INTERMEDIATE", "SPHERE", "ball"),
    ("CYLINDER", "INTERMEDIATE", "TUBE", "ball"),
    ("PLANE", "INTERMEDIATE", "FLAT", "ball"),
    ("BOX", "INTERMEDIATE", "BOX", "cube"),
    ("SPHERE", "REFLECTION", "SPHERE", "ball"),  # INFINITE: Texture Coordinate > Reflection
])
def test_baked_layer_matches_cycles_own_projection(bpy_module, scene, s_map, o_map, projection, shape):
    """On a surface held by an empty, a baked layer is Cycles' Image Texture projection of
    the empty's object coordinates (through a Mapping of scale 0.5, location 0.5): render
    both and compare what they read from the texture."""
    bpy = bpy_module
    from pipeline.reference import temporarily
    if shape == "ball":
        # A reflection turns twice as fast as the normal: a finer ball keeps the baked
        # layer's interpolation error below what this test measures.
        obj = _ball(bpy, scene, 128 if o_map == "REFLECTION" else 32)
    else:
        bpy.ops.mesh.primitive_cube_add(size=1.6, location=(0.3, 0.2, 0.5), rotation=(0.3, 0.2, 0.4))
        obj = bpy.context.active_object
    empty = bpy.data.objects.new("Frame", None)
    empty.location, empty.rotation_euler = obj.location, obj.rotation_euler
    empty.scale = (0.8, 0.8, 0.8) if shape == "cube" else (1.3, 1.3, 1.3)
    scene.collection.objects.link(empty)
    bpy.context.view_layer.update()
    for o in scene.objects:
        o.select_set(o == obj)
    sb.camera(scene, (0.3, -4.0, 1.6), (0.3, 0.2, 0.5), lens=50, size=(48, 48))
    reflection = o_map == "REFLECTION"
    surface = {"surface": 'INFINITE'} if reflection else {"surface": 'OBJECT', "surface_object": "Frame"}
    assert bpy.ops.umbra.bake_uv(s_map=s_map, o_map=o_map, **surface) == {'FINISHED'}
    # A 64 x 64 image whose texels hold their own centre's (u, v): sampled with Closest,
    # it reads the UV a pixel sees, to the texel.
    size = 64
    image = bpy.data.images.new("uv code", size, size, float_buffer=True)
    jj, ii = np.mgrid[0:size, 0:size]
    code = np.zeros((size, size, 4), np.float32)
    code[..., 0], code[..., 1], code[..., 3] = (ii + 0.5) / size, (jj + 0.5) / size, 1.0
    # (A float image is linear already; changing its colour space would regenerate it.)
    image.pixels.foreach_set(code.ravel())
    image.update()

    def render(baked):
        from addon import compat
        mat = bpy.data.materials.new("probe")
        tree = compat.node_tree(mat)
        nodes, links = tree.nodes, tree.links
        nodes.clear()
        out, emit, tex = nodes.new("ShaderNodeOutputMaterial"), nodes.new("ShaderNodeEmission"), nodes.new("ShaderNodeTexImage")
        tex.image, tex.interpolation = image, 'Closest'
        if baked:
            uvmap = nodes.new("ShaderNodeUVMap")
            uvmap.uv_map = f"Umbra {s_map} {o_map}"
            links.new(uvmap.outputs["UV"], tex.inputs["Vector"])
        else:
            coord, mapping = nodes.new("ShaderNodeTexCoord"), nodes.new("ShaderNodeMapping")
            coord.object = empty
            mapping.inputs["Location"].default_value = (0.5, 0.5, 0.5)
            mapping.inputs["Scale"].default_value = (0.5, 0.5, 0.5)
            tex.projection = projection
            links.new(coord.outputs["Reflection" if reflection else "Object"], mapping.inputs["Vector"])
            links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        links.new(tex.outputs["Color"], emit.inputs["Color"])
        links.new(emit.outputs["Emission"], out.inputs["Surface"])
        obj.data.materials.clear()
        obj.data.materials.append(mat)
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "probe.exr")
            with temporarily([(scene.render, "engine", 'CYCLES'), (scene.cycles, "samples", 1),
                              (scene.cycles, "pixel_filter_type", 'BOX'), (scene.cycles, "filter_width", 0.01),
                              (scene.view_settings, "view_transform", 'Standard'),
                              (scene.render.image_settings, "file_format", 'OPEN_EXR'),
                              (scene.render.image_settings, "color_depth", '32'),
                              (scene.render, "filepath", path)]):
                bpy.ops.render.render(write_still=True)
            img = bpy.data.images.load(path)
            px = np.empty(48 * 48 * 4, np.float32)
            img.pixels.foreach_get(px)
            bpy.data.images.remove(img)
        return px.reshape(48, 48, 4)

    a, b = render(True), render(False)
    seen = (b[..., 3] > 0.5) & (b[..., :2].sum(axis=2) > 0)
    assert seen.sum() > 300
    du = np.abs(a[..., 0] - b[..., 0])[seen]
    du = np.minimum(du, 1.0 - du) * size  # u is periodic
    dv = np.abs(a[..., 1] - b[..., 1])[seen] * size
    err = np.maximum(du, dv)
    # Sub-texel agreement away from where the baked layer's linear interpolation across a
    # face departs from the exact projection (near the poles, across box edges).
    assert err.mean() <= 0.5 and np.percentile(err, 90) <= 1.0
