"""The normals Umbra's terminator rule reads are the ones Cycles shades with.

A mesh whose only sharpness is ``sharp_face`` (smooth arches with sharp flat fronts, as an
architect shades them) is drawn by Cycles with vertex normals averaged over every face,
the sharp ones included, not with Blender's split corner normals (see
``addon.scene_read.shading_normals``).  The group scene of issue 13 lost about 31 pixels at
256 px to that: arch tops near the terminator that Cycles lights."""
import os
import tempfile

import numpy as np

from pipeline import scan_meshes
from pipeline import scene_build as sb
from tests.helpers import saved_blend

SIZE = (96, 96)


def _arcade_at_the_terminator(scene, size):
    """Three arches lit along their row by a sun behind them (the group scene's light),
    seen from the front and above: the tops of the extrados near the back edge are at the
    terminator and their normals lean to the sharp back face in Cycles."""
    sb.plane(scene, "Ground", 10.0)
    scan_meshes.arcade(scene, "Arcade", 3, (0, 0, 0))
    sb.sun(scene, "Sun", 32.0, 160.0)
    sb.camera(scene, (1.5, -4.5, 3.2), (0, 0, 0.8), lens=35.0, size=size)
    return scene


def _cycles_normals(bpy, scene, size):
    """Cycles' shading normal (the Geometry node's Normal) at each pixel centre, world
    space, ``(h, w, 3)`` with row 0 at the top."""
    from addon import compat
    from pipeline.reference import cycles_settings, temporarily
    mat = bpy.data.materials.new("Umbra Test Normal")
    tree = compat.node_tree(mat)
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    emit = tree.nodes.new("ShaderNodeEmission")
    geometry = tree.nodes.new("ShaderNodeNewGeometry")
    remap = tree.nodes.new("ShaderNodeVectorMath")
    remap.operation = 'MULTIPLY_ADD'
    remap.inputs[1].default_value = (0.5, 0.5, 0.5)
    remap.inputs[2].default_value = (0.5, 0.5, 0.5)
    tree.links.new(geometry.outputs["Normal"], remap.inputs[0])
    tree.links.new(remap.outputs[0], emit.inputs["Color"])
    tree.links.new(emit.outputs[0], out.inputs["Surface"])
    world = bpy.data.worlds.new("Umbra Test Black")
    world.color = (0.0, 0.0, 0.0)
    render = scene.render
    width, height = size
    settings = cycles_settings(scene, 1) + [
        (render, "resolution_x", width), (render, "resolution_y", height), (render, "resolution_percentage", 100),
        (scene, "world", world), (scene.view_layers[0], "material_override", mat),
        (scene.view_settings, "view_transform", 'Standard'), (scene.view_settings, "look", 'None'),
        (render.image_settings, "file_format", 'OPEN_EXR'), (render.image_settings, "color_depth", '32'),
        (scene.cycles, "pixel_filter_type", 'BOX'), (scene.cycles, "filter_width", 0.01)]
    with tempfile.TemporaryDirectory(prefix="umbra_normals_") as tmp:
        path = os.path.join(tmp, "normal.exr")
        with temporarily(settings + [(render, "filepath", path)]):
            bpy.ops.render.render(write_still=True)
        image = bpy.data.images.load(path)
        pixels = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        bpy.data.images.remove(image)
    return pixels.reshape(height, width, 4)[::-1, :, :3].astype(np.float64) * 2.0 - 1.0


def test_smooth_normals_beside_sharp_faces_are_cycles_vertex_normals(scene):
    import bpy

    from addon import scene_read
    from addon.camera_view import visible_surface
    from addon.render_evaluation import as_rendered
    _arcade_at_the_terminator(scene, SIZE)
    cycles = _cycles_normals(bpy, scene, SIZE).reshape(-1, 3)
    with as_rendered(bpy.context):
        depsgraph = bpy.context.evaluated_depsgraph_get()
        meshes = scene_read.camera_meshes(scene)
        seen = visible_surface(scene, depsgraph, meshes, SIZE)
        arcade = [m.name for m in meshes].index("Arcade")
        start = int(np.searchsorted(seen.owners, arcade))
        on = np.flatnonzero(seen.owners[seen.face] == arcade)
        corner = scene_read.world_corner_normals(meshes[arcade], depsgraph, seen.face[on] - start)
    ours = np.einsum("ki,kij->kj", seen.weights[on], corner)
    ours /= np.linalg.norm(ours, axis=1, keepdims=True)
    off = np.linalg.norm(cycles[np.flatnonzero(seen.covered)[on]] - ours, axis=1)
    assert len(on) > 500
    # Pixel centres on an edge between two faces may land on either: a few may differ.
    # With Blender's split corner normals about 30% of the arcade's pixels were off by
    # more than 0.05 (up to 0.89).
    assert np.mean(off > 0.05) < 0.01, (np.mean(off > 0.05), off.max())


def test_arch_tops_at_the_terminator_match_cycles(bpy_module, tmp_path):
    from pipeline.compare import compare
    scene = sb.empty_scene()
    _arcade_at_the_terminator(scene, (160, 160))
    for obj in scene.objects:
        obj.select_set(False)
    path = saved_blend(bpy_module, tmp_path, "arcade_terminator")
    results = compare(path, str(tmp_path / "out"), ["shadow_volume", "scanline"], log=lambda *_: None)
    rows = {r["method"]: r for r in results["methods"]}
    for method in ("shadow_volume", "scanline"):
        assert rows[method]["status"] == "ok" and rows[method]["iou"] >= 0.995, (method, rows[method].get("iou"))


def test_shading_normals_follow_cycles_domain_rule(scene):
    """All smooth, all sharp, or a sharp edge among them: Blender's corner normals, as
    Cycles reads them; only sharp faces among smooth ones switch to vertex normals."""
    from addon import scene_read
    v, f = scan_meshes.arch_arrays(segments=8)
    obj = sb.mesh_object(scene, "Arch", v, f)
    mesh = obj.data
    mesh.shade_smooth()

    def corner_normals():
        out = np.empty(len(mesh.loops) * 3, dtype=np.float32)
        mesh.corner_normals.foreach_get("vector", out)
        return out.reshape(-1, 3)

    np.testing.assert_allclose(scene_read.shading_normals(mesh), corner_normals(), atol=1e-6)
    sharp = mesh.attributes.new("sharp_face", 'BOOLEAN', 'FACE')
    flat = np.zeros(len(mesh.polygons), dtype=bool)
    flat[-2:] = True  # the feet
    sharp.data.foreach_set("value", flat)
    mesh.update()
    vertex = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertex_normals.foreach_get("vector", vertex)
    corner_vert = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corner_vert)
    got = scene_read.shading_normals(mesh)
    smooth_corners = np.arange(mesh.polygons[-2].loop_start)
    np.testing.assert_allclose(got[smooth_corners], vertex.reshape(-1, 3)[corner_vert[smooth_corners]], atol=1e-6)
    assert not np.allclose(got, corner_normals(), atol=1e-3)
    edge = mesh.attributes.new("sharp_edge", 'BOOLEAN', 'EDGE')
    edges = np.zeros(len(mesh.edges), dtype=bool)
    edges[0] = True
    edge.data.foreach_set("value", edges)
    mesh.update()
    np.testing.assert_allclose(scene_read.shading_normals(mesh), corner_normals(), atol=1e-6)
