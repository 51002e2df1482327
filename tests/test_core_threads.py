"""The compiled rasterizer's threads and on-disk cache (addon/core/jit.py)."""
import os
import subprocess
import sys

import numpy as np
import pytest

from addon.core import jit
from addon.core.raster import depth_map, fragment_batches, rasterize, to_clip
from pipeline.scene_build import uv_sphere_arrays
from tests.helpers import tilted_camera

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _scene():
    """A dense sphere over a floor, in perspective, with faces across the near plane."""
    v, f = uv_sphere_arrays(96, 48, 1.0, (0, 0, 1.2))
    floor = np.array([[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], float)
    v = np.vstack([v, floor])
    f = np.vstack([f, len(v) - 4 + np.array([[0, 1, 2], [0, 2, 3]])])
    return to_clip(tilted_camera(), v), f


def _everything(clip, f, w, h):
    r = rasterize(clip, f, w, h)
    frags = [np.concatenate(parts) for parts in zip(*fragment_batches(clip, f, w, h, far_clip=False))]
    return [r.face, r.depth, depth_map(clip, f, w, h)] + frags


def test_one_thread_and_two_threads_give_the_same_bits(monkeypatch):
    if jit.numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba started with one thread on this machine")
    clip, f = _scene()
    results = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("UMBRA_THREADS", threads)
        assert jit.set_threads() == int(threads)
        results[threads] = _everything(clip, f, 173, 141)
    assert results["1"][0].max() >= 0 and (results["1"][0] >= 0).mean() > 0.3
    for one, two in zip(results["1"], results["2"]):
        assert one.dtype == two.dtype and np.array_equal(one, two)


def test_shadow_map_passes_give_the_same_bits_on_one_and_two_threads(monkeypatch):
    """Pass 1 (a cube map: its faces sorted into views, each banded) and pass 2 (the
    compiled lookup, per point) do not depend on the number of threads."""
    from addon.core.geometry import Light
    from addon.core.raster import unproject
    from addon.core.shadow_map import cube_views, lookup, render_map
    if jit.numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba started with one thread on this machine")
    v, f = uv_sphere_arrays(96, 48, 1.0, (0, 0, 1.2))
    v = np.vstack([v, [[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]]])
    f = np.vstack([f, len(v) - 4 + np.array([[0, 1, 2], [0, 2, 3]])])
    lamp = Light.point((0.8, -0.5, 4.0))
    clip, _ = _scene()
    camera = rasterize(clip, f, 120, 100)
    pix = np.flatnonzero(camera.covered.reshape(-1))
    results = {}
    for threads in ("1", "2"):
        monkeypatch.setenv("UMBRA_THREADS", threads)
        shadow_map = render_map(cube_views(lamp, v, 96), v, f)
        points = unproject(np.eye(4), camera.depth, pix, 120, 100)
        normals = np.tile([0.0, 0.0, 1.0], (len(points), 1))
        results[threads] = shadow_map.depths + [points, lookup(shadow_map, points, normals, lamp, kernel=3)]
    assert 0 < (results["1"][-1] < 0.5).sum() < len(pix)
    for one, two in zip(results["1"], results["2"]):
        assert np.array_equal(one, two)


def test_umbra_threads_caps_the_setting_and_bad_values_fall_back(monkeypatch):
    monkeypatch.setenv("UMBRA_THREADS", "1")
    jit.use_threads(2)
    try:
        assert jit.thread_count() == 1
        monkeypatch.setenv("UMBRA_THREADS", "many")
        assert jit.thread_count() == min(2, jit.numba.config.NUMBA_NUM_THREADS)
        monkeypatch.delenv("UMBRA_THREADS")
        jit.use_threads(0)
        assert jit.thread_count() == jit.numba.config.NUMBA_NUM_THREADS
        monkeypatch.setenv("UMBRA_THREADS", "100000")
        assert jit.thread_count() == jit.numba.config.NUMBA_NUM_THREADS
    finally:
        jit.use_threads(0)


def test_a_second_session_loads_the_kernels_from_the_cache():
    code = ("import numpy as np\n"
            "from addon.core import raster\n"
            "clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [0, 1, 0, 1.0]])\n"
            "raster.rasterize(clip, np.array([[0, 1, 2]]), 8, 8)\n"
            "k = raster._zbuffer_bands.stats\n"
            "print(sum(k.cache_hits.values()), sum(k.cache_misses.values()))\n")
    run = lambda: subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                                 check=True).stdout.split()
    run()  # compiles (and caches) unless an earlier session did
    hits, misses = run()
    assert int(hits) >= 1 and int(misses) == 0


def test_a_read_only_install_puts_the_cache_in_a_user_folder(tmp_path):
    # Root may write anywhere, so "read-only" is os.access saying no for the sources' folder.
    code = ("import os\n"
            "real = os.access\n"
            "os.access = lambda p, m: False if p.endswith(os.path.join('addon', 'core')) else real(p, m)\n"
            "import addon.core.jit\n"
            "print(os.environ['NUMBA_CACHE_DIR'])\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == str(tmp_path / "umbra" / "numba") and os.path.isdir(out)
