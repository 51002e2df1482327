"""Baked shadows through real glTF clients (issue 15): Blender's exporter with its default
options, the Khronos validator, a fresh bpy scene that re-imports the file and renders it
with Cycles (shadows off) against the Cycles reference (shadows on), and the viewer page
in headless Chromium.  The clients come from clients/package.json (``make clients``) and
Debian's chromium; where they are missing the tests that need them skip and say so."""
import json
import re
import os
import shutil
import struct
import subprocess

import numpy as np
import pytest

from addon import compat

from pipeline import scene_build as sb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLIENTS = os.path.join(ROOT, "clients")
BUILTIN = ("sphere_on_plane", "two_polygons", "occluders", "textured")


def _need_validator():
    if shutil.which("node") is None:
        pytest.skip("node is not installed (CI installs it; see .ci/run)")
    if not os.path.isdir(os.path.join(CLIENTS, "node_modules", "gltf-validator")):
        pytest.skip("clients/node_modules is missing: run `make clients`")


def _need_chromium():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.skip("chromium is not installed (apt-get install chromium; CI installs it)")
    if not os.path.exists(os.path.join(CLIENTS, "viewer.bundle.js")):
        pytest.skip("clients/viewer.bundle.js is missing: run `make clients`")
    return path


def validate(path):
    """The Khronos validator's report of ``path`` (clients/validate.js)."""
    out = subprocess.run(["node", os.path.join(CLIENTS, "validate.js"), str(path)], capture_output=True, text=True,
                         check=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


def glb_json(path):
    """The JSON chunk of a .glb."""
    data = open(path, "rb").read()
    length, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A
    return json.loads(data[20:20 + length])


def _gltf(bpy):
    from addon.operators.export_gltf import ensure_gltf_exporter
    ensure_gltf_exporter()


def _default_export(bpy, path):
    """File > Export > glTF 2.0 as a new user does it: every option at its default."""
    _gltf(bpy)
    assert bpy.ops.export_scene.gltf(filepath=str(path)) == {'FINISHED'}
    return glb_json(path)


def _uv_plane(bpy, scene, name, size):
    obj = sb.plane(scene, name, size)
    layer = obj.data.uv_layers.new(name="UVMap")
    co = np.array([v.co[:] for v in obj.data.vertices])
    corner_vert = [loop.vertex_index for loop in obj.data.loops]
    layer.uv.foreach_set("vector", (co[corner_vert, :2] / size + 0.5).astype(np.float32).ravel())
    return obj


def image_material(bpy, name="Checker", n=64):
    """A material whose Base Color is an Image Texture: a packed 8-bit checker."""
    image = bpy.data.images.new(f"{name} Image", n, n, alpha=False)
    v, u = np.mgrid[0:n, 0:n]
    grey = np.where(((u // 8) + (v // 8)) % 2 == 0, 0.85, 0.45)
    rgba = np.stack([grey, grey * 0.9, grey * 0.7, np.ones_like(grey)], -1).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    mat = bpy.data.materials.new(name)
    compat.node_tree(mat)  # nodes on, on releases before 5.0
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    return mat


def _mesh_nodes(doc):
    return [n for n in doc["nodes"] if "mesh" in n]


def _factor(material):
    return material["pbrMetallicRoughness"].get("baseColorFactor", [1.0, 1.0, 1.0, 1.0])


def test_default_export_after_the_database_holds_each_receiver_once_with_real_materials(bpy_module, scene, tmp_path):
    bpy = bpy_module
    sb.plane(scene, "Ground", 8.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60, 20)
    shade = scene.umbra.polygon_db_shade
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    doc = _default_export(bpy, tmp_path / "db.glb")
    names = sorted(n["name"] for n in _mesh_nodes(doc))
    # The hidden sources stay out: only their fragments, one joined object for all receivers.
    assert names == ["Umbra Polygon DB"]
    materials = {m["name"]: m for m in doc["materials"]}
    for mesh in doc["meshes"]:
        assert all("material" in p for p in mesh["primitives"])  # none falls back to glTF's default
    lit, dark = materials["Umbra Default"], materials["Umbra Default (Umbra shaded)"]
    for m in (lit, dark):
        assert m["pbrMetallicRoughness"].get("metallicFactor", 1.0) == 0.0
        assert m.get("doubleSided") is True
    np.testing.assert_allclose(np.array(_factor(dark)[:3]) / np.array(_factor(lit)[:3]), shade, rtol=1e-5)


def test_an_image_textured_receiver_is_darkened_by_a_base_colour_factor(bpy_module, scene, tmp_path):
    bpy = bpy_module
    floor = _uv_plane(bpy, scene, "Floor", 8.0)
    floor.data.materials.append(image_material(bpy))
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60, 20)
    scene.umbra.polygon_db_shade = 0.3
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    doc = _default_export(bpy, tmp_path / "tex.glb")
    materials = {m["name"]: m for m in doc["materials"]}
    lit, dark = materials["Checker"], materials["Checker (Umbra shaded)"]
    assert "baseColorTexture" in lit["pbrMetallicRoughness"] and "baseColorTexture" in dark["pbrMetallicRoughness"]
    np.testing.assert_allclose(_factor(lit)[:3], 1.0)
    np.testing.assert_allclose(_factor(dark)[:3], 0.3, rtol=1e-5)
    # The .blend itself shows the shadow too: the shaded copy multiplies the texture.
    shaded = bpy.data.materials["Checker (Umbra shaded)"]
    mix = shaded.node_tree.nodes["Principled BSDF"].inputs["Base Color"].links[0].from_node
    assert mix.type == 'MIX' and mix.blend_type == 'MULTIPLY'


def test_a_vertex_coloured_receiver_keeps_its_colours_darkened(bpy_module, scene, tmp_path):
    bpy = bpy_module
    ground = sb.plane(scene, "Ground", 8.0)
    colour = ground.data.color_attributes.new("Col", 'FLOAT_COLOR', 'POINT')
    colour.data.foreach_set("color", np.tile([0.9, 0.3, 0.2, 1.0], len(ground.data.vertices)).astype(np.float32))
    mat = bpy.data.materials.new("Painted")
    compat.node_tree(mat)
    attr = mat.node_tree.nodes.new("ShaderNodeVertexColor")
    attr.layer_name = "Col"
    mat.node_tree.links.new(attr.outputs["Color"], mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"])
    ground.data.materials.append(mat)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60, 20)
    shade = scene.umbra.polygon_db_shade
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    doc = _default_export(bpy, tmp_path / "vc.glb")
    materials = {m["name"]: m for m in doc["materials"]}
    np.testing.assert_allclose(_factor(materials["Painted (Umbra shaded)"])[:3], shade, rtol=1e-5)
    np.testing.assert_allclose(_factor(materials["Painted"])[:3], 1.0)
    ground_mesh = next(m for m in doc["meshes"] if m["name"] == "Umbra Polygon DB")
    assert all("COLOR_0" in p["attributes"] for p in ground_mesh["primitives"])


def test_removing_the_database_gives_the_default_export_its_sources_back(bpy_module, scene, tmp_path):
    bpy = bpy_module
    from addon.operators.polygon_db import remove_database
    sb.plane(scene, "Ground", 8.0)
    sb.uv_sphere(scene, "Ball", 16, 8, 1.0, (0, 0, 2.0))
    sb.sun(scene, "Sun", 60, 20)
    assert bpy.ops.umbra.polygon_db() == {'FINISHED'}
    remove_database(scene)
    doc = _default_export(bpy, tmp_path / "plain.glb")
    assert sorted(n["name"] for n in _mesh_nodes(doc)) == ["Ball", "Ground"]
    assert not bpy.data.objects["Ground"].hide_render and bpy.data.objects["Ground"].visible_get()


def _fragments_of_no_area(doc, path):
    """How many of the file's triangles have no area (float32 positions, as a viewer reads them)."""
    data = open(path, "rb").read()
    json_length = struct.unpack_from("<I", data, 12)[0]
    binary = data[20 + json_length + 8:]
    zero = 0
    for mesh in doc["meshes"]:
        for prim in mesh["primitives"]:
            pos, idx = doc["accessors"][prim["attributes"]["POSITION"]], doc["accessors"][prim["indices"]]

            def read(acc, dtype, width):
                view = doc["bufferViews"][acc["bufferView"]]
                start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
                return np.frombuffer(binary, dtype, acc["count"] * width, start).reshape(-1, width)
            v = read(pos, np.float32, 3).astype(np.float64)
            f = read(idx, {5121: np.uint8, 5123: np.uint16, 5125: np.uint32}[idx["componentType"]], 1).reshape(-1, 3)
            t = v[f]
            e = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
            longest = np.max([np.linalg.norm(t[:, i] - t[:, (i + 1) % 3], axis=1) for i in range(3)], axis=0)
            zero += int(np.sum(np.linalg.norm(e, axis=1) <= 1e-6 * longest ** 2))
    return zero


def _load(bpy, name):
    from pipeline import scenes
    if name == "textured_floor":
        _textured_floor_scene(bpy)
    else:
        scenes.load(name)
    return bpy.context.scene


def _textured_floor_scene(bpy):
    """The built-in 'textured' scene with an image texture on its floor."""
    from pipeline import scenes
    scenes.load("textured")
    floor = bpy.data.objects["Floor"]
    layer = floor.data.uv_layers.get("UVMap") or floor.data.uv_layers.new(name="UVMap")
    co = np.array([v.co[:] for v in floor.data.vertices])
    corner_vert = [loop.vertex_index for loop in floor.data.loops]
    layer.uv.foreach_set("vector", (co[corner_vert, :2] / 10.0 + 0.5).astype(np.float32).ravel())
    floor.data.materials.clear()
    floor.data.materials.append(image_material(bpy))


def _iou(a, b, domain):
    from addon.core.metrics import compare_masks
    return compare_masks(a, b, domain)["iou"]


@pytest.fixture(scope="module", params=BUILTIN + ("textured_floor",))
def built(request, bpy_module, tmp_path_factory):
    """One scene, its Cycles reference and its render without shadows, the database built
    once, and its files: Blender's default export (``default.glb``), Umbra's export
    (``scene.glb``) and the viewer page, for the tests below to read."""
    bpy = bpy_module
    from addon import scene_read
    from pipeline.export import build, render_unshadowed, view_of, viewer_html
    from pipeline.reference import render_visibility
    name = request.param
    out = tmp_path_factory.mktemp(name)
    scene = _load(bpy, name)
    light = scene_read.chosen_light(scene)
    size = (scene.render.resolution_x, scene.render.resolution_y)
    reference = render_visibility(scene, light, size)
    before = render_unshadowed(scene, light, size)
    assert build(bpy.context, "polygon_db") == {'FINISHED'}
    _default_export(bpy, out / "default.glb")
    assert bpy.ops.umbra.export_gltf(filepath=str(out / "scene.glb")) == {'FINISHED'}
    (out / "viewer.html").write_text(viewer_html(str(out / "scene.glb")), encoding="utf-8")
    return {"name": name, "out": out, "reference": reference, "before": before, "size": size,
            "shade": scene.umbra.polygon_db_shade, "view": view_of(scene)}


def test_every_exported_file_is_valid_and_has_no_triangle_of_no_area(built):
    _need_validator()
    for path in (built["out"] / "default.glb", built["out"] / "scene.glb"):
        report = validate(path)
        assert report["errors"] == 0 and report["warnings"] == 0, report["messages"]
        assert _fragments_of_no_area(glb_json(path), path) == 0


def test_the_viewer_page_in_chromium_shows_the_cycles_shadows(built):
    chromium = _need_chromium()
    from matplotlib.image import imread
    if built["name"] == "textured_floor":
        pytest.skip("the page's dark region is read against one base colour; the textured floor is checked "
                    "through Cycles")
    html, size, reference = built["out"] / "viewer.html", built["size"], built["reference"]
    page = html.read_text(encoding="utf-8")
    # Everything inline: no script, style or image the page would have to fetch.
    assert not re.search(r"<(script|link|img)\b[^>]*\b(src|href)=", page)
    shot = built["out"] / "shot.png"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                    "--disable-background-networking", "--disable-component-update", "--disable-sync",
                    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                    f"--user-data-dir={built['out'] / 'profile'}", "--virtual-time-budget=20000",
                    f"--window-size={size[0]},{size[1]}", f"--screenshot={shot}", f"file://{html}"],
                   capture_output=True, timeout=180, check=True)
    grey = imread(str(shot))[..., :3].mean(axis=2)
    assert grey.shape == (size[1], size[0])
    # Unlit: lit fragments show their base colour (0.8, sRGB 0.91), shaded ones Shade of it.
    srgb = [1.055 * c ** (1 / 2.4) - 0.055 for c in (0.8, 0.8 * built["shade"])]
    shadow = grey < 0.5 * sum(srgb)
    iou = _iou(shadow, reference.shadow, reference.domain)
    print(f"chromium {built['name']}: IoU {iou:.4f}")
    assert iou >= 0.99, f"{built['name']}: IoU {iou:.4f}"


def test_the_default_export_re_imported_and_rendered_without_shadows_shows_cycles_shadows(bpy_module, built):
    bpy = bpy_module
    from pipeline.export import pose_view, render_unshadowed
    bpy.ops.wm.read_homefile(use_empty=True)
    _gltf(bpy)
    assert bpy.ops.import_scene.gltf(filepath=str(built["out"] / "default.glb")) == {'FINISHED'}
    fresh = bpy.context.scene
    light = pose_view(fresh, built["view"])
    after = render_unshadowed(fresh, light, built["size"])
    before, reference = built["before"], built["reference"]
    ratio = np.divide(after, before, out=np.ones_like(after), where=before > 1e-6)
    dark = ratio < 0.5 * (1.0 + built["shade"])
    assert reference.shadow.sum() > 50
    iou = _iou(dark, reference.shadow, reference.domain)
    print(f"re-imported {built['name']}: IoU {iou:.4f}")
    assert iou >= 0.99, f"{built['name']}: IoU {iou:.4f}"


@pytest.mark.parametrize("name", ("occluders", "textured"))
def test_ground_shadow_exports_are_valid_and_hold_the_grounds_shadows(bpy_module, tmp_path, name):
    _need_validator()
    from pipeline.export import export
    glb, html = export(name, str(tmp_path), "ground_plane", log=lambda line: None)
    report = validate(glb)
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"]
    doc = glb_json(glb)
    names = [n["name"] for n in _mesh_nodes(doc)]
    assert "Umbra Shadows" in names  # every caster's shadow, in one mesh
    # The sources are the scene itself here: every one of them once, beside its shadow.
    assert len(names) == len(set(names))
    assert os.path.getsize(html) > os.path.getsize(glb)


def test_default_export_after_ground_shadows_holds_each_object_once(bpy_module, tmp_path):
    bpy = bpy_module
    from pipeline import scenes
    from pipeline.export import build
    scenes.load("sphere_on_plane")
    assert build(bpy.context, "ground_plane") == {'FINISHED'}
    doc = _default_export(bpy, tmp_path / "ground.glb")
    assert sorted(n["name"] for n in _mesh_nodes(doc)) == ["Ground", "Sphere", "Umbra Shadows"]


def test_default_export_after_shadow_volumes_leaves_the_volumes_out(bpy_module, tmp_path):
    # A volume is a closed wire mesh hidden from renders; exported as a solid it would hide
    # the scene in any viewer.
    bpy = bpy_module
    from pipeline import scenes
    scenes.load("sphere_on_plane")
    assert bpy.ops.umbra.shadow_volume() == {'FINISHED'}
    assert any(o.get("umbra_kind") == "shadow_volume" for o in bpy.data.objects)
    doc = _default_export(bpy, tmp_path / "volumes.glb")
    assert sorted(n["name"] for n in _mesh_nodes(doc)) == ["Ground", "Sphere"]


def test_the_export_command_writes_the_file_and_the_page(bpy_module, tmp_path):
    from pipeline.cli import main
    if not os.path.exists(os.path.join(CLIENTS, "viewer.bundle.js")):
        pytest.skip("clients/viewer.bundle.js is missing: run `make clients`")
    assert main(["export", "two_polygons", "--out", str(tmp_path)]) == 0
    doc = glb_json(tmp_path / "scene.glb")
    assert sorted(n["name"] for n in _mesh_nodes(doc)) == ["Umbra Polygon DB"]
    assert doc.get("cameras")  # the page opens from the scene camera
    assert "umbra-glb" in (tmp_path / "viewer.html").read_text(encoding="utf-8")
    with pytest.raises(SystemExit) as exit_:
        main(["export", "two_polygons", "--out", str(tmp_path), "--method", "nope"])
    assert exit_.value.code == 2  # an unknown method is refused before any work
