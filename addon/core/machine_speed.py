"""How fast this machine runs Umbra's kind of work at this moment: the unit of AUTO's
cost estimates (addon.core.auto).

Why: seconds fitted once hold only on the machine and under the load they were fitted
at.  Fitted on two cores shared by nine busy processes, AUTO's estimates were 5 to 10
times too high on the same machine idle.  So the cost constants are counted in probes,
and a probe is timed when a choice is made: a tiny, fixed workload of the same kind as
the methods (the numba rasterizer over a small mesh, then the numpy array work of a
terminator band: barycentrics, cross products, a sort), a few milliseconds.  A loaded or
slower machine slows it as it slows the methods; every estimate scales with it, so the
choice itself does not depend on it, only the seconds shown.
"""
import time

import numpy as np

#: The probe's image side and its mesh's rings (a UV ball of 2 * RINGS * RINGS triangles).
PROBE_SIDE = 128
PROBE_RINGS = 64
#: Rounds are timed until this many seconds have passed (at least PROBE_ROUNDS of them);
#: the probe is their mean, so that a moment of contention is averaged over a twentieth
#: of a second, as a method's seconds average it, whatever the machine's speed.
PROBE_BUDGET = 0.05
PROBE_ROUNDS = 2
#: A probe is reused for this many seconds (a choice asks several estimates at once), then
#: timed again, since the load changes.
PROBE_LIFE = 20.0

_last = {"at": -1e300, "seconds": 0.0, "warm": False}


def _probe_inputs():
    """The fixed workload's arrays: clip-space vertices ``(n, 4)`` and faces ``(m, 3)`` of
    a UV ball filling most of the probe image, and points ``(k, 3)`` for the numpy part."""
    rings = PROBE_RINGS
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, 2 * rings, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    v = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3) * 0.8
    i, j = np.meshgrid(np.arange(rings), np.arange(2 * rings), indexing="ij")
    a = i * 2 * rings + j
    b = i * 2 * rings + (j + 1) % (2 * rings)
    c, d = a + 2 * rings, b + 2 * rings
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    clip = np.column_stack([v[:, 0], v[:, 1], 0.5 + 0.4 * v[:, 2], np.ones(len(v))])
    rng = np.random.default_rng(7)
    points = rng.normal(size=(20_000, 3))
    return clip, faces.astype(np.int64), points


_INPUTS = []


def _one_round():
    from .raster import rasterize
    if not _INPUTS:
        _INPUTS.append(_probe_inputs())
    clip, faces, points = _INPUTS[0]
    raster = rasterize(clip, faces, PROBE_SIDE, PROBE_SIDE)
    # The array work round a terminator band: per-point triangles, cross products,
    # barycentric weights, a sort of the hits.
    tri = points[:, None, :] + points[::-1, None, :] * np.array([0.0, 0.5, 1.0])[None, :, None]
    ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    w = np.einsum("ij,ij->i", np.cross(points - tri[:, 0], tri[:, 2] - tri[:, 0]), ng)
    return int(raster.face.max()) + int(np.argsort(w)[0])


def probe_seconds(fresh=False):
    """Seconds of one round of the probe workload on this machine now (the mean over
    PROBE_BUDGET seconds of rounds), reused for PROBE_LIFE seconds unless ``fresh``.  The first call of a
    session runs it once untimed (numba loads its compiled kernels then)."""
    now = time.perf_counter()
    if not fresh and now - _last["at"] < PROBE_LIFE and _last["seconds"] > 0:
        return _last["seconds"]
    if not _last["warm"]:
        _one_round()
        _last["warm"] = True
    start = time.perf_counter()
    rounds = 0
    while rounds < PROBE_ROUNDS or time.perf_counter() - start < PROBE_BUDGET:
        _one_round()
        rounds += 1
    seconds = (time.perf_counter() - start) / rounds
    _last.update(at=time.perf_counter(), seconds=max(seconds, 1e-6))
    return _last["seconds"]
