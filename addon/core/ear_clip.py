"""Ear clipping of many small polygons at once, compiled: the mesh writer's cut of faces
with straight corners (``addon.mesh_write.clean_polygons``) into triangles of positive
area that keep every corner, so no T-junction opens.

A written mesh's fragments are mostly triangles, a few of them with a vertex of a
neighbour put into an edge (a T-junction), which float32 makes a straight corner.  A
scanned model's fragments hold tens of thousands of such faces; one Python call per
face was a quarter of the bunny's build.  Here every ring is clipped in one compiled
loop, by the same rule as before: an ear with a straight corner is never cut, and ears
beside a straight corner go first (they give it a diagonal, which no other ear can);
what is left once only straight corners remain has no area.
"""
import numpy as np

from . import jit


def ear_clip_rings(points, sizes, straight, floor):
    """Triangles covering each of many simple polygons.

    Parameters
    ----------
    points : (c, 3) float64
        The polygons' corners, one polygon after another, in order round each.
    sizes : (r,) int64
        Corners of each polygon.
    straight : float
        A corner whose edges turn by less than this (the sine of the angle) is straight.
    floor : float
        And so is one whose triangle's height is at most this (a float32 step).

    Returns
    -------
    triangles : (t, 3) int64
        Rows of ``points``, each triangle wound as its polygon, of positive area.
    ring : (t,) int64
        The polygon of each, in polygon order (a polygon's triangles in clipping order).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    sizes = np.asarray(sizes, dtype=np.int64)
    if not len(sizes) or not len(points):
        return np.zeros((0, 3), dtype=np.int64), np.zeros(0, dtype=np.int64)
    starts = np.cumsum(sizes) - sizes
    owner = np.repeat(np.arange(len(sizes)), sizes)
    local = np.arange(len(points)) - starts[owner]
    present = sizes > 0
    # Each polygon seen along the axis its normal (Newell's, about its centroid) is
    # nearest: the other two coordinates keep its shape and its corners' order.
    centre = np.zeros((len(sizes), 3))
    centre[present] = np.add.reduceat(points, starts[present], axis=0) / sizes[present, None]
    rel = points - centre[owner]
    nxt = starts[owner] + (local + 1) % np.maximum(sizes[owner], 1)
    normal = np.zeros((len(sizes), 3))
    normal[present] = np.add.reduceat(np.cross(rel, rel[nxt]), starts[present], axis=0)
    axis = np.argmax(np.abs(normal), axis=1)
    keep = np.array([[1, 2], [0, 2], [0, 1]])[axis[owner]]
    xy = np.take_along_axis(points, keep, axis=1)
    twice = xy[:, 0] * xy[nxt, 1] - xy[nxt, 0] * xy[:, 1]
    area = np.zeros(len(sizes))
    area[present] = np.add.reduceat(twice, starts[present])
    # Clockwise in that view: clipped counter-clockwise from the last corner back, then
    # each triangle turned round again, so it keeps the polygon's winding.
    flip = area < 0
    order = np.where(flip[owner], starts[owner] + sizes[owner] - 1 - local, np.arange(len(points)))
    xy = np.ascontiguousarray(xy[order])
    out = np.empty((int(np.maximum(sizes - 2, 0).sum()), 3), dtype=np.int64)
    out_ring = np.empty(len(out), dtype=np.int64)
    n = _clip_all(xy, starts, sizes, float(straight), float(floor), out, out_ring)
    triangles, ring = order[out[:n]], out_ring[:n]
    triangles = np.where(flip[ring][:, None], triangles[:, ::-1], triangles)
    return triangles, ring


@jit.kernel
def _cross(xy, o, u, v):
    return (xy[u, 0] - xy[o, 0]) * (xy[v, 1] - xy[o, 1]) - (xy[u, 1] - xy[o, 1]) * (xy[v, 0] - xy[o, 0])


@jit.kernel
def _flat(xy, i, j, l, straight, floor):
    """The corner at ``j`` between ``i`` and ``l`` is straight (mesh_write._flat in 2-D)."""
    ax, ay = xy[i, 0] - xy[j, 0], xy[i, 1] - xy[j, 1]
    bx, by = xy[l, 0] - xy[j, 0], xy[l, 1] - xy[j, 1]
    twice = abs(ax * by - ay * bx)
    cx, cy = ax - bx, ay - by
    longest = np.sqrt(max(ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy))
    return twice <= longest * max(straight * longest, floor)


@jit.kernel
def _clip_all(xy, starts, sizes, straight, floor, out, out_ring):
    t = 0
    ring = np.empty(int(sizes.max()), dtype=np.int64)
    flat = np.empty(int(sizes.max()), dtype=np.bool_)
    for r in range(len(sizes)):
        m = sizes[r]
        if m < 3:
            continue  # every corner dropped as straight: nothing with an area
        s = starts[r]
        for k in range(m):
            ring[k] = s + k
        while m > 3:
            for k in range(m):
                flat[k] = _flat(xy, ring[(k - 1) % m], ring[k], ring[(k + 1) % m], straight, floor)
            first, chosen = -1, -1
            for k in range(m):
                i, j, l = ring[(k - 1) % m], ring[k], ring[(k + 1) % m]
                if flat[k] or _cross(xy, i, j, l) <= 0:
                    continue
                ear = True
                for q in range(m):
                    p = ring[q]
                    if p == i or p == j or p == l:
                        continue
                    if _cross(xy, i, j, p) >= 0 and _cross(xy, j, l, p) >= 0 and _cross(xy, l, i, p) >= 0:
                        ear = False
                        break
                if not ear:
                    continue
                if first < 0:
                    first = k
                if flat[(k - 1) % m] or flat[(k + 1) % m]:
                    chosen = k
                    break
            if chosen < 0:
                chosen = first
            if chosen < 0:
                break  # only straight corners left: no area remains
            out[t, 0], out[t, 1], out[t, 2] = ring[(chosen - 1) % m], ring[chosen], ring[(chosen + 1) % m]
            out_ring[t] = r
            t += 1
            for k in range(chosen, m - 1):
                ring[k] = ring[k + 1]
            m -= 1
        if m == 3 and not _flat(xy, ring[0], ring[1], ring[2], straight, floor) \
                and _cross(xy, ring[0], ring[1], ring[2]) > 0:
            out[t, 0], out[t, 1], out[t, 2] = ring[0], ring[1], ring[2]
            out_ring[t] = r
            t += 1
    return t
