"""The command line under hostile arguments (issue 16): each is an ``umbra: ...`` line on
stderr and exit code 2, before any work, never a traceback."""
import os
import subprocess
import sys

import pytest

from pipeline.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize("argv", [
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--resolution", "0", "0"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--resolution", "-1", "-1"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--resolution", "1", "1"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--resolution", "99999", "1"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--resolution", "99999", "99999"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--samples", "0"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--samples", "-1"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--bake-sizes", "0"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--bake-sizes", "x"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/o", "--methods", "foo"],
    ["compare", "sphere_on_plane", "--out", "{tmp}/afile"],
    ["compare", "nope", "--out", "{tmp}/o"],
    ["atlas", "--out", "{tmp}/o", "--shard", "x"],
    ["atlas", "--out", "{tmp}/o", "--shard", "1/0"],
    ["atlas", "--out", "{tmp}/o", "--scenes", "nope"],
    ["atlas", "--out", "{tmp}/afile"],
    ["sweep", "shadow_map", "--scene", "sphere_on_plane", "--out", "{tmp}/o", "--map-resolutions", "abc"],
    ["sweep", "shadow_map", "--scene", "sphere_on_plane", "--out", "{tmp}/o", "--map-resolutions", "16384"],
    ["sweep", "shadow_map", "--scene", "sphere_on_plane", "--out", "{tmp}/o", "--map-resolutions", "0"],
    ["stability", "--out", "{tmp}/o", "--sweeps", "nope"],
    ["stability", "--out", "{tmp}/afile"],
    ["bench", "--methods", "foo"],
    ["bench", "--triangles", "x"],
    ["scenes", "nope"],
    ["soft", "sphere_on_plane", "--out", "{tmp}/o", "--light-samples", "0"],
    ["soft", "sphere_on_plane", "--out", "{tmp}/o", "--light-size", "-1"],
    ["extension", "--out", "{tmp}/afile"],
])
def test_bad_arguments_exit_2_with_an_umbra_line(tmp_path, capsys, argv):
    (tmp_path / "afile").write_text("not a folder")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "umbra: " in err and "Traceback" not in err


def test_the_shard_message_is_sane(capsys):
    with pytest.raises(SystemExit):
        main(["atlas", "--out", "/tmp", "--shard", "1/0"])
    err = capsys.readouterr().err
    assert "between 1 and 0" not in err and "1/0" in err


def _run(*args):
    return subprocess.run([sys.executable, "-m", "pipeline", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("content", [b"garbage, not a blend", None])
def test_a_corrupt_or_truncated_blend_is_an_umbra_error(tmp_path, content):
    path = tmp_path / "broken.blend"
    if content is None:
        from pipeline import scenes
        source = scenes.path_of("two_polygons")
        if not scenes.is_current("two_polygons"):
            scenes.build(["two_polygons"])
        with open(source, "rb") as f:
            content = f.read()[:3000]
    path.write_bytes(content)
    done = _run("compare", str(path), "--out", str(tmp_path / "o"), "--resolution", "16", "16")
    assert done.returncode == 2, done.stderr
    assert "umbra: Cannot open" in done.stderr and "Traceback" not in done.stderr


def test_sweep_and_texture_without_a_camera_are_umbra_errors(bpy_module, scene, tmp_path):
    bpy = bpy_module
    from pipeline import scene_build as sb
    sb.plane(scene, "Ground", 10.0)
    sb.sun(scene, "Sun", 50, 30)
    path = str(tmp_path / "nocam.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    assert main(["sweep", "shadow_map", "--scene", path, "--out", str(tmp_path / "s"),
                 "--map-resolutions", "64", "--resolution", "16", "16"]) == 2
    assert main(["texture", path, "--out", str(tmp_path / "t"), "--resolution", "16", "16"]) == 2


def test_sweep_with_one_large_map_runs(bpy_module, scene, tmp_path):
    """``--map-resolutions 4096`` alone used to end in ``max()`` of an empty list."""
    bpy = bpy_module
    from pipeline import scene_build as sb
    from pipeline.sweep import sweep_shadow_map
    sb.plane(scene, "Ground", 10.0)
    sb.uv_sphere(scene, "Ball", 8, 4, 1.0, (0, 0, 1.5))
    sb.sun(scene, "Sun", 50, 30)
    sb.camera(scene, (0, -9, 5), (0, 0, 0.5), size=(16, 16))
    path = str(tmp_path / "one.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    result = sweep_shadow_map(path, str(tmp_path / "s"), (16, 16), (4096,), biases=(1.0,), kernels=(1,),
                              log=lambda *_: None)
    assert {r["resolution"] for r in result["rows"]} == {4096}
