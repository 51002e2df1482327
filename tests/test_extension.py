"""The extension zip installs like Blender's "Install from Disk" would load it."""
import importlib.metadata
import os
import subprocess
import sys
import tomllib
import zipfile

from pipeline.extension import build_zip, this_platform

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_zip_has_the_manifest_at_its_root_carries_its_wheels_and_registers(tmp_path):
    path = build_zip(str(tmp_path / "dist"))
    platform = this_platform()
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        info = tomllib.loads(z.read("blender_manifest.toml").decode())
        assert "__init__.py" in names and "core/raster.py" in names
        assert not any("__pycache__" in n for n in names)
        # Installed extensions live under their id as the package name.
        z.extractall(tmp_path / "extensions" / info["id"])
    assert info["id"] == "umbra" and info["type"] == "add-on" and info["schema_version"] == "1.0.0"
    assert tuple(int(x) for x in info["blender_version_min"].split(".")) >= (4, 2, 0)
    assert os.path.basename(path) == f"umbra-{info['version']}-{platform}.zip"
    # The compiled kernels' packages travel with it, the versions the tests ran with, for
    # the platform the manifest names (a Blender install has no numba of its own).
    assert info["platforms"] == [platform]
    carried = [w.removeprefix("./") for w in info["wheels"]]
    assert sorted(os.path.basename(w).split("-")[0] for w in carried) == ["llvmlite", "numba"]
    for wheel in carried:
        assert wheel in names
        name, version = os.path.basename(wheel).split("-")[:2]
        assert version == importlib.metadata.version(name) and "-cp311-" in wheel
    # Blender installs the wheels into the extensions' site-packages: do the same, and a
    # fresh Blender process, without the repository on its path and with numba only from
    # those wheels, loads the package and rasterizes.
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", "--target",
                    str(site), *[str(tmp_path / "extensions" / "umbra" / w) for w in carried]], check=True)
    code = (
        "import sys; sys.path.insert(0, sys.argv[2]); "
        "import bpy, addon_utils; sys.path.insert(0, sys.argv[1]); "
        "mod = addon_utils.enable('umbra', default_set=True, persistent=False); "
        "assert mod is not None and hasattr(bpy.types.Scene, 'umbra'); "
        "assert hasattr(bpy.types, 'UMBRA_OT_ground_shadow') and hasattr(bpy.types, 'UMBRA_PT_main'); "
        "import numpy as np, numba, umbra.core.raster as raster; "
        "clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [-1, 1, 0, 1]], dtype=np.float64); "
        "face = raster.rasterize(clip, np.array([[0, 1, 2]]), 8, 8).face; "
        "print('registered', mod.__file__, numba.__file__, int((face == 0).sum()))"
    )
    # (A timeout: on bpy 4.5 such a process used to hang at exit, see addon/compat.py.)
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "extensions"), str(site)], cwd=str(tmp_path),
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    words = out.stdout.split("registered", 1)[1].split()
    assert str(tmp_path) in words[0] and words[1].startswith(str(site))
    assert int(words[2]) > 0  # the kernel compiled from the carried numba drew the triangle


def test_a_pipeline_process_exits_cleanly_on_every_release(tmp_path):
    """A bpy process that registered Umbra and built, saved and opened a scene exits with
    status 0: bpy 4.2 used to die at exit with a segmentation fault and 4.5 to hang for
    ever, both because Blender's call-backs kept the bpy module alive (addon/compat.py)."""
    code = (
        "import sys, bpy; sys.path.insert(0, sys.argv[1]); "
        "from pipeline.blender_env import ensure_addon; ensure_addon(); "
        "from pipeline import scenes; scenes.two_polygons(); "
        "bpy.ops.wm.save_as_mainfile(filepath=sys.argv[2]); bpy.ops.wm.open_mainfile(filepath=sys.argv[2]); "
        "assert bpy.ops.umbra.render_mask(method='GROUND_PLANE') == {'FINISHED'}; print('done')"
    )
    out = subprocess.run([sys.executable, "-c", code, ROOT, str(tmp_path / "scene.blend")], cwd=str(tmp_path),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "done" in out.stdout
