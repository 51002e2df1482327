"""The built-in scenes are built by the running Blender release, not read from files saved
by another (5.0's .blend format is "not a blend file" to 4.2): docs/blender-versions.md."""
import os


def test_a_built_in_scene_is_the_one_this_release_built(bpy_module, tmp_path, monkeypatch):
    bpy = bpy_module
    from addon.compat import RELEASE
    from pipeline import scenes
    monkeypatch.setattr(scenes, "SCENE_DIR", str(tmp_path))
    assert scenes.load("two_polygons") == "two_polygons"
    path = tmp_path / RELEASE / "two_polygons.blend"
    assert os.path.samefile(bpy.data.filepath, path)
    # The file was saved by the running release.
    assert tuple(bpy.data.version[:2]) == tuple(bpy.app.version[:2])
    assert {"Polygon A", "Polygon B", "Sun"} <= set(bpy.data.objects.keys())
    assert scenes.is_current("two_polygons")


def test_a_scene_built_from_older_code_is_rebuilt(bpy_module, tmp_path, monkeypatch):
    from addon.compat import RELEASE
    from pipeline import scenes
    monkeypatch.setattr(scenes, "SCENE_DIR", str(tmp_path))
    assert scenes.build(["two_polygons"]) == [str(tmp_path / RELEASE / "two_polygons.blend")]
    assert scenes.build(["two_polygons"], if_missing=True) == []
    # The code that built it has changed since (another stamp): --if-missing builds it again.
    (tmp_path / RELEASE / "two_polygons.blend.source").write_text("built from other code\n")
    assert not scenes.is_current("two_polygons")
    assert scenes.build(["two_polygons"], if_missing=True) == [str(tmp_path / RELEASE / "two_polygons.blend")]
    assert scenes.is_current("two_polygons")
