"""addon.core.ground_batch: many casters' ground shadows in one pass give each caster the
polygons ``ground_shadow`` gives it alone (up to where each loop starts)."""
import numpy as np
import pytest

from addon.core.errors import LightPlacementError
from addon.core.geometry import Light, Plane
from addon.core.ground_batch import _loops, ground_shadows
from addon.core.ground_shadow import ground_shadow
from addon.core.silhouette import chain_loops
from pipeline.scene_build import uv_sphere_arrays
from tests.helpers import cube_arrays

GROUND = Plane.from_point_normal((0, 0, 0), (0, 0, 1))
HULL = np.array([[-6.0, -6.0], [6.0, -6.0], [6.0, 6.0], [-6.0, 6.0]])


def _canonical(mesh):
    """The faces of ``mesh`` as sorted tuples of rounded corners, each loop rotated to
    start at its smallest corner."""
    out, start = [], 0
    for size in mesh.sizes:
        pts = [tuple(np.round(mesh.vertices[c], 9)) for c in mesh.corners[start:start + size]]
        k = pts.index(min(pts))
        out.append(tuple(pts[k:] + pts[:k]))
        start += size
    return sorted(out)


def _scene(rng, n):
    """Spheres, cubes, open quads and a bow-tie pair of triangles at random places: some
    sunk into the ground, some past its edge."""
    parts = []
    for i in range(n):
        centre = np.array([rng.uniform(-7, 7), rng.uniform(-7, 7), rng.uniform(-0.3, 2.5)])
        kind = i % 4
        if kind == 0:
            v, f = uv_sphere_arrays(int(rng.integers(4, 12)), int(rng.integers(3, 7)), rng.uniform(0.2, 0.6), centre)
        elif kind == 1:
            v, f = cube_arrays(rng.uniform(0.2, 0.8), centre)
        elif kind == 2:
            v = centre + np.array([[-0.4, -0.3, 0.0], [0.4, -0.3, 0.1], [0.4, 0.3, 0.3], [-0.4, 0.3, 0.2]])
            f = np.array([[0, 1, 2], [0, 2, 3]])
        else:
            # Two triangles that touch at one corner: a pinch, left to ground_shadow.
            v = centre + np.array([[0, 0, 0.5], [0.5, 0.2, 0.5], [0.4, 0.5, 0.5], [-0.5, -0.2, 0.5],
                                   [-0.4, -0.5, 0.5]])
            f = np.array([[0, 1, 2], [0, 3, 4]])
        parts.append((np.asarray(v, float), np.asarray(f, np.int64), None))
    return parts


def _with_edge_ids(parts):
    """Each part with the edge ids of its triangles' sides, as Blender gives them."""
    out = []
    for v, f, _ in parts:
        start, end = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
        key = np.minimum(start, end) * len(v) + np.maximum(start, end)
        out.append((v, f, np.unique(key, return_inverse=True)[1].reshape(-1, 3).astype(np.int64)))
    return out


@pytest.mark.parametrize("light", [Light.sun((0.3, -0.4, 1.0)), Light.point((0.5, 0.4, 9.0))])
@pytest.mark.parametrize("hull", [None, HULL])
@pytest.mark.parametrize("edge_ids", [False, True])
def test_each_caster_gets_the_polygons_ground_shadow_gives_it(light, hull, edge_ids):
    parts = _scene(np.random.default_rng(3), 40)
    parts = _with_edge_ids(parts) if edge_ids else parts
    got = ground_shadows(parts, GROUND, light, lift=0.01, ground_hull=hull)
    assert got.batched.any() and not got.batched.all()  # both paths are exercised
    for c, (v, f, e) in enumerate(parts):
        alone = ground_shadow(v, f, GROUND, light, face_edges=e, lift=0.01, ground_hull=hull)
        faces = np.flatnonzero(got.source == c)
        assert got.modes[c] == alone.mode and got.reasons[c] == alone.reason
        starts = np.cumsum(got.mesh.sizes) - got.mesh.sizes
        corners = np.concatenate([got.mesh.corners[starts[i]:starts[i] + got.mesh.sizes[i]] for i in faces]) \
            if len(faces) else np.zeros(0, np.int64)
        from addon.core.ground_shadow import PolygonMesh
        mine = PolygonMesh(got.mesh.vertices, corners, got.mesh.sizes[faces])
        assert _canonical(mine) == _canonical(alone.mesh), c
    assert np.all(np.diff(got.source) >= 0)  # each caster's faces together, in caster order
    # Large casters go alone, with the same polygons.
    alone = ground_shadows(parts, GROUND, light, lift=0.01, ground_hull=hull, alone_faces=0)
    assert not alone.batched.any() and alone.modes == got.modes
    assert _canonical(alone.mesh) == _canonical(got.mesh) and np.array_equal(alone.source, got.source)


def test_loops_by_doubling_are_the_loops_of_a_walk():
    rng = np.random.default_rng(1)
    ids = rng.permutation(200)
    sizes = [3, 7, 1, 50, 139]
    edges, start = [], 0
    for s in sizes:
        cycle = ids[start:start + s]
        edges += [(cycle[i], cycle[(i + 1) % s]) for i in range(s)]
        start += s
    edges = np.array(edges)[rng.permutation(len(edges))]
    seq, loop, starts, counts = _loops(edges, 200)
    walked = sorted(tuple(np.roll(lp, -int(np.argmin(lp)))) for lp in chain_loops(edges, 200))
    mine = sorted(tuple(seq[a:a + n]) for a, n in zip(starts, counts))
    assert mine == walked and np.array_equal(loop, np.repeat(np.arange(len(counts)), counts))


def test_an_error_names_its_caster():
    parts = [(*cube_arrays(1.0, (0, 0, 1)), None), (*cube_arrays(1.0, (3, 0, 1)), None)]
    with pytest.raises(LightPlacementError, match="^Box: The sun is below"):
        ground_shadows(parts, GROUND, Light.sun((0.2, 0, -1.0)), names=["Box", "Other"])
    # A point light that grazes the second caster only.
    parts[1] = (*cube_arrays(1.0, (9, 0, 4.7)), None)
    with pytest.raises(LightPlacementError, match="^Other: "):
        ground_shadows(parts, GROUND, Light.point((0, 0, 5.0)), names=["Box", "Other"])


def test_could_be_flat_keeps_every_mesh_fit_plane_takes():
    from addon.core.errors import UmbraError
    from addon.core.geometry import fit_plane
    from addon.core.ground_batch import could_be_flat
    rng = np.random.default_rng(5)
    parts = []
    for i in range(60):
        v = rng.uniform(-1, 1, (12, 3)) * [1.0, 1.0, 0.0]
        # Flat, a hair from flat (either side of fit_plane's limit), or round; tilted,
        # small and far from the origin.
        v[:, 2] = rng.choice([0.0, 1e-6, 3e-5, 0.3]) * rng.uniform(-1, 1, len(v))
        rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        v = v @ rot.T * rng.choice([1e-3, 1.0, 50.0]) + rng.choice([0.0, 1e3]) * rng.normal(size=3)
        parts.append((v, np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11]])))
    maybe = could_be_flat(parts)
    flat = []
    for v, f in parts:
        try:
            fit_plane(v)
            flat.append(True)
        except UmbraError:
            flat.append(False)
    flat = np.array(flat)
    assert np.all(maybe[flat]) and flat.any() and not maybe[~flat].all() and (~maybe).any()
