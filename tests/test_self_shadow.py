"""Self-shadowing smooth meshes, as scans are: the volumes and the scan-line method
against Cycles on scanned models and scan-like meshes built here, and the ray query
their terminator bands rely on."""
import numpy as np
import pytest

from addon.core import ray_query
from addon.core.tolerance import TOL
from pipeline import scan_meshes

#: Small enough for CI (a few seconds a scene), large enough to see a terminator band.
SIZE = (112, 112)


def _every_pair(origins, to_light, distance, vertices, faces):
    hit = np.zeros(len(origins), dtype=bool)
    ray_query._every_pair(hit, origins, to_light, distance, vertices, faces, np.arange(len(origins)),
                          np.arange(len(faces)), float(np.abs(vertices).max()) + 1.0, TOL)
    return hit


@pytest.mark.parametrize("light", ["sun", "point", "inside"])
def test_ray_query_meets_what_every_pair_meets(light):
    v, f = scan_meshes.noise_sphere_arrays(3)
    rng = np.random.default_rng(4)
    origins = v[rng.integers(0, len(v), 600)] * 1.003 + rng.normal(scale=0.02, size=(600, 3))
    if light == "sun":
        d = np.tile(np.array([0.3, -0.4, 0.8]) / np.linalg.norm([0.3, -0.4, 0.8]), (len(origins), 1))
        distance = np.full(len(origins), np.inf)
    else:
        # A lamp beside the stone, or one inside it (rays every way: no one view holds them).
        lamp = np.array([2.0, -1.0, 1.5]) if light == "point" else np.array([0.0, 0.05, 0.1])
        d = lamp - origins
        distance = np.linalg.norm(d, axis=1)
        d /= distance[:, None]
    got = ray_query.occluded(origins, d, distance, v, f)
    assert 0 < got.sum() < len(origins)
    np.testing.assert_array_equal(got, _every_pair(origins, d, distance, v, f))


@pytest.mark.parametrize("light", ["sun", "point"])
def test_ray_query_memory_does_not_grow_with_its_candidate_pairs(light):
    # Issue 13: about 11,000 rays on a text scene listed every candidate (ray, triangle)
    # pair at once and grew to some 22 GB.  Here 3,000 rays rise through 400 stacked
    # sheets, 1.2 M candidate pairs (406 MB at peak when they were listed): the query must
    # answer as brute force does with a small fraction of that (numpy reports its arrays to
    # tracemalloc).
    import tracemalloc
    rng = np.random.default_rng(7)
    sheets = 400
    z = np.repeat(np.linspace(1.0, 5.0, sheets), 4)
    square = np.array([[-2, -2], [2, -2], [2, 2], [-2, 2]], float)
    v = np.column_stack([np.tile(square, (sheets, 1)), z])
    f = (np.arange(sheets)[:, None, None] * 4 + np.array([[0, 1, 2], [0, 2, 3]])).reshape(-1, 3)
    origins = np.column_stack([rng.uniform(-1.5, 1.5, (3000, 2)), np.zeros(3000)])
    if light == "sun":
        d = np.tile([0.0, 0.0, 1.0], (len(origins), 1))
        distance = np.full(len(origins), np.inf)
    else:
        d = np.array([0.0, 0.0, 3.0]) - origins  # the light between the sheets
        distance = np.linalg.norm(d, axis=1)
        d /= distance[:, None]
    ray_query.occluded(origins[:10], d[:10], distance[:10], v, f)  # kernels loaded first
    tracemalloc.start()
    try:
        got = ray_query.occluded(origins, d, distance, v, f)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert got.all()
    assert peak < 20e6, f"{peak / 1e6:.0f} MB for 1.2 M candidate pairs"
    np.testing.assert_array_equal(got[:200], _every_pair(origins[:200], d[:200], distance[:200], v, f))


def test_ray_query_segments_stop_at_the_light_and_skip_their_start():
    roof_v = np.array([[-1, -1, 2], [1, -1, 2], [1, 1, 2], [-1, 1, 2]], float)
    roof_f = np.array([[0, 1, 2], [0, 2, 3]])
    origins = np.array([[0.2, 0.1, 0.0], [0.2, 0.1, 0.0], [0.2, 0.1, 2.0], [3, 0, 0]])
    up = np.tile([0.0, 0.0, 1.0], (4, 1))
    distance = np.array([np.inf, 1.5, np.inf, np.inf])  # the second's light is under the roof
    assert ray_query.occluded(origins, up, distance, roof_v, roof_f).tolist() == [True, False, False, False]


def test_scan_like_meshes_are_closed_and_curved():
    from addon.core.silhouette import is_closed
    v, f = scan_meshes.icosphere_arrays(2)
    assert len(f) == 320 and is_closed(f, len(v))
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0)
    v, f = scan_meshes.noise_sphere_arrays(3)
    assert is_closed(f, len(v)) and np.ptp(np.linalg.norm(v, axis=1)) > 0.3  # lumpy, not a ball
    v, q = scan_meshes.arcade_arrays(3)
    tri = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    assert is_closed(tri, len(v))
    volume = np.einsum("ij,ij->i", v[tri[:, 0]], np.cross(v[tri[:, 1]], v[tri[:, 2]])).sum() / 6.0
    assert volume > 0  # outward


def _compare(bpy, tmp_path, name, methods, **kw):
    from pipeline.compare import compare
    scene = scan_meshes.build(name, SIZE, **kw)
    if scene is None:
        pytest.skip(f"the model of '{name}' is not in {scan_meshes.MODELS}")
    for obj in scene.objects:
        obj.select_set(False)
    path = str(tmp_path / f"{name}.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    results = compare(path, str(tmp_path / "out"), list(methods), log=lambda *_: None)
    return {r["method"]: r for r in results["methods"]}


@pytest.mark.parametrize("name, kw", [("suzanne_tilted", {"levels": 3}), ("arcade_sun", {"segments": 200}),
                                      ("bunny_sun", {"decimate": 0.08}), ("spot_wall", {})],
                         ids=["suzanne", "arcade", "bunny", "spot"])
def test_smooth_self_shadows_match_cycles(bpy_module, tmp_path, name, kw):
    # Wherever a smooth mesh shadows itself (brows on a face, one arch on the next, ears
    # on a back), the terminator band is tested ray by ray, whatever the mesh's size:
    # no budget leaves it lit.
    rows = _compare(bpy_module, tmp_path, name, ["shadow_volume", "scanline"], **kw)
    for method in ("shadow_volume", "scanline"):
        assert rows[method]["status"] == "ok" and rows[method]["iou"] >= 0.995, rows[method]
    assert rows["shadow_volume"]["params"]["terminator"] == "ray"


@pytest.mark.parametrize("light", ["sun", "point"])
def test_one_ray_query_with_owners_meets_what_one_query_per_owner_meets(light):
    """The volume mask asks once for every object's self-shadow rays (each against its
    own faces): the same answer as one call per object, which cost a call's overhead per
    object on scenes of thousands."""
    v, f = scan_meshes.noise_sphere_arrays(3)
    parts_v = [v + [3.0 * k, 0.0, 0.0] for k in range(3)]
    vertices = np.vstack(parts_v)
    faces = np.vstack([f + k * len(v) for k in range(3)])
    face_owner = np.repeat(np.arange(3), len(f))
    rng = np.random.default_rng(8)
    ray_owner = rng.integers(0, 3, 900)
    origins = v[rng.integers(0, len(v), 900)] * 1.003 + rng.normal(scale=0.02, size=(900, 3))
    origins += np.column_stack([3.0 * ray_owner, np.zeros(900), np.zeros(900)])
    if light == "sun":
        d = np.tile(np.array([0.8, -0.3, 0.5]) / np.linalg.norm([0.8, -0.3, 0.5]), (900, 1))
        distance = np.full(900, np.inf)
    else:
        d = np.array([3.0, -1.0, 4.0]) - origins
        distance = np.linalg.norm(d, axis=1)
        d /= distance[:, None]
    scale = float(np.abs(vertices).max()) + 1.0
    got = ray_query.occluded(origins, d, distance, vertices, faces, scale=scale, ray_owner=ray_owner,
                             face_owner=face_owner)
    each = np.zeros(900, dtype=bool)
    for k in range(3):
        sel = ray_owner == k
        each[sel] = ray_query.occluded(origins[sel], d[sel], distance[sel], vertices, faces[face_owner == k],
                                       scale=scale)
    assert 0 < got.sum() < 900
    np.testing.assert_array_equal(got, each)
    # Against every object's faces the rays meet more (the neighbours shadow them too).
    assert ray_query.occluded(origins, d, distance, vertices, faces, scale=scale).sum() >= got.sum()
