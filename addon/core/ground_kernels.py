"""The compiled passes of one caster's ground shadow (addon.core.ground_shadow): which
faces throw the shadow and the directed boundary of those faces, over the caster's
faces as they are (a mask per face, no copies of the light-facing ones).

Each pass is linear in the faces; the arithmetic is numpy's, written out in the same
order, so the results are the bits the numpy expressions they replace gave.
"""
import numpy as np

from . import jit


def edge_ids(faces, n_vertices):
    """``(m, 3) int64``: an id per undirected side of each face (corner i to i + 1), the
    rank of its ``(low, high)`` vertex pair; for callers that know no edges of their own.

    The ranks keep the order of the pairs, so :func:`lit_boundary` lists the boundary in
    the order the sort-based ``silhouette.boundary_edges`` gives."""
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    start = faces.reshape(-1)
    end = faces[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(start, end) * np.int64(max(n_vertices, 1)) + np.maximum(start, end)
    _, inverse = np.unique(key, return_inverse=True)
    return inverse.reshape(-1, 3).astype(np.int64)


def is_closed(faces, face_edges):
    """True when every side id of ``faces`` ``(m, 3)`` is met as often in one direction as
    in the other (``silhouette.is_closed`` given edge ids)."""
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    ids = np.ascontiguousarray(face_edges, dtype=np.int64).reshape(-1, 3)
    return bool(_balanced(faces, ids, _n_ids(ids)))


def face_sides(faces, coords, eps2, two_sided):
    """``(m,) int8``: +1 for a face whose shadow turns counter-clockwise by more than
    ``eps2`` (twice its area), -1 for one turning clockwise by as much when
    ``two_sided`` (an open caster, whose back faces block light too), else 0.

    ``coords`` ``(n, 2) float64``: the vertices' shadows in the plane."""
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    coords = np.ascontiguousarray(coords, dtype=np.float64)
    out = np.empty(len(faces), dtype=np.int8)
    jit.set_threads()
    _sides(faces, coords, float(eps2), bool(two_sided), out)
    return out


def lit_boundary(faces, face_edges, side, return_ids=False):
    """The directed boundary ``(e, 2) int64`` of the faces with ``side`` != 0, those of
    side -1 turned round: ``silhouette.boundary_edges`` of the light-facing faces (same
    edges, same order), without gathering them first.  With ``return_ids``, also each
    edge's id ``(e,) int64``."""
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    ids = np.ascontiguousarray(face_edges, dtype=np.int64).reshape(-1, 3)
    edges, edge_ids_ = _lit_boundary(faces, ids, _n_ids(ids), np.ascontiguousarray(side, dtype=np.int8))
    return (edges, edge_ids_) if return_ids else edges


def boundary_without(edges, ids, faces, face_edges, side, drop):
    """``lit_boundary(faces, face_edges, side)`` with the faces ``drop`` ``(m,) bool`` left
    out, worked out from that boundary ``edges`` ``(e, 2)`` and its ``ids`` ``(e,)`` and
    the dropped faces alone: a boundary is a sum over faces, so leaving faces out takes
    their sides off it (same edges, same order, at the cost of the dropped faces)."""
    f, fe, turned = faces[drop], face_edges[drop].reshape(-1), np.repeat(side[drop] < 0, 3)
    a, b = f.reshape(-1), f[:, [1, 2, 0]].reshape(-1)
    a, b = np.where(turned, b, a), np.where(turned, a, b)
    start = np.concatenate([edges[:, 0], a])
    end = np.concatenate([edges[:, 1], b])
    weight = np.where(start < end, 1, -1) * np.concatenate([np.ones(len(edges), np.int64),
                                                            np.full(len(a), -1, np.int64)])
    uniq, first, inverse = np.unique(np.concatenate([ids, fe]), return_index=True, return_inverse=True)
    net = np.bincount(inverse.reshape(-1), weights=weight, minlength=len(uniq)).round().astype(np.int64)
    lo, hi = np.minimum(start, end)[first], np.maximum(start, end)[first]
    fwd, back = net > 0, net < 0
    forward = np.repeat(np.column_stack([lo, hi])[fwd], net[fwd], axis=0)
    backward = np.repeat(np.column_stack([hi, lo])[back], -net[back], axis=0)
    return np.concatenate([forward, backward]).astype(np.int64).reshape(-1, 2)


def narrow_faces(faces, side, coords, floor):
    """``(m,) bool``: the faces with ``side`` != 0 whose shadow is narrower than ``floor``
    (twice its area under ``floor`` times its longest side), each taken the way round
    ``side`` gives it."""
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    out = np.zeros(len(faces), dtype=np.bool_)
    jit.set_threads()
    _narrow(faces, np.ascontiguousarray(side, dtype=np.int8), np.ascontiguousarray(coords, dtype=np.float64),
            float(floor), out)
    return out


def box(points):
    """``(lo (3,), hi (3,), finite)``: the smallest and largest coordinates of ``points``
    ``(n, 3) float64`` (n > 0) and whether every one is a finite number, in one pass
    (``geometry.bounds`` and ``np.isfinite`` make four over a dense caster)."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    lo, hi = np.empty(3), np.empty(3)
    finite = _box(points, lo, hi)
    return lo, hi, bool(finite)


def indices_within(faces, n):
    """True when every entry of ``faces`` is in ``[0, n)``, in one pass."""
    return bool(_within(np.ascontiguousarray(faces, dtype=np.int64).reshape(-1), int(n)))


@jit.kernel
def _box(points, lo, hi):
    finite = True
    for r in range(3):
        lo[r], hi[r] = points[0, r], points[0, r]
    for i in range(len(points)):
        for r in range(3):
            x = points[i, r]
            if not np.isfinite(x):
                finite = False
            if x < lo[r]:
                lo[r] = x
            if x > hi[r]:
                hi[r] = x
    return finite


@jit.kernel
def _within(flat, n):
    for i in range(len(flat)):
        if flat[i] < 0 or flat[i] >= n:
            return False
    return True


def convex_hull(points):
    """``polygon2d.convex_hull`` of ``points`` ``(n, 2)`` for a dense caster's footprint:
    the same counter-clockwise hull ``(h, 2)`` (strictly convex corners, starting at the
    lowest x, then y), with the points inside a polygon of extremes dropped before the
    sort, not after, and the monotone chain compiled (a Python loop per point took
    seconds on a 1M-triangle caster's half a million vertices)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) > 64:
        pts = pts[~_inside_extremes(pts)]
    if len(pts):
        order = np.lexsort((pts[:, 1], pts[:, 0]))
        pts = pts[order]
        new = np.ones(len(pts), dtype=bool)
        new[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        pts = pts[new]
    if len(pts) < 3:
        return pts
    out = np.empty((2 * len(pts), 2))
    return out[:_chain(np.ascontiguousarray(pts), out)].copy()


def _inside_extremes(pts, n_directions=16):
    """``(n,) bool``: the points strictly inside the convex polygon of the points extreme
    in ``n_directions`` directions taken counter-clockwise (Akl-Toussaint); such a
    point is on no hull, so leaving it out changes no hull."""
    angle = 2.0 * np.pi * np.arange(n_directions) / n_directions
    directions = np.ascontiguousarray(np.column_stack([np.cos(angle), np.sin(angle)]))
    pts = np.ascontiguousarray(pts)
    ext = pts[_extremes(pts, directions)]
    keep = np.any(ext != np.roll(ext, 1, axis=0), axis=1)
    ext = np.ascontiguousarray(ext[keep])
    inside = np.zeros(len(pts), dtype=np.bool_)
    if len(ext) >= 3:
        _inside_convex(pts, ext, inside)
    return inside


@jit.kernel
def _extremes(pts, directions):
    best = np.full(len(directions), -np.inf)
    at = np.zeros(len(directions), np.int64)
    for i in range(len(pts)):
        for d in range(len(directions)):
            h = pts[i, 0] * directions[d, 0] + pts[i, 1] * directions[d, 1]
            if h > best[d]:
                best[d], at[d] = h, i
    return at


@jit.kernel
def _inside_convex(pts, ext, inside):
    m = len(ext)
    # A disc about the corners' mean just inside every side: a point in it is inside
    # without the test against every side (most of a dense footprint).
    cx, cy = 0.0, 0.0
    for e in range(m):
        cx += ext[e, 0] / m
        cy += ext[e, 1] / m
    r2 = np.inf
    for e in range(m):
        ox, oy = ext[e, 0], ext[e, 1]
        dx, dy = ext[(e + 1) % m, 0] - ox, ext[(e + 1) % m, 1] - oy
        d = (dx * (cy - oy) - dy * (cx - ox)) / np.sqrt(dx * dx + dy * dy)
        r2 = min(r2, d * d if d > 0 else 0.0)
    r2 *= 1.0 - 1e-6
    for i in range(len(pts)):
        px, py = pts[i, 0], pts[i, 1]
        inside[i] = True
        if (px - cx) * (px - cx) + (py - cy) * (py - cy) < r2:
            continue
        for e in range(m):
            ox, oy = ext[e, 0], ext[e, 1]
            ax, ay = ext[(e + 1) % m, 0], ext[(e + 1) % m, 1]
            if not ((ax - ox) * (py - oy) - (ay - oy) * (px - ox) > 0):
                inside[i] = False
                break


@jit.kernel
def _chain(pts, out):
    """Andrew's monotone chain over lexicographically sorted ``pts``: the lower half, then
    the upper, each without its last point, into ``out``; returns the corner count."""
    n = len(pts)
    half = np.empty((n, 2))
    total = 0
    for direction in range(2):
        k = 0
        for s in range(n):
            i = s if direction == 0 else n - 1 - s
            px, py = pts[i, 0], pts[i, 1]
            while k >= 2:
                ox, oy, ax, ay = half[k - 2, 0], half[k - 2, 1], half[k - 1, 0], half[k - 1, 1]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) <= 0:
                    k -= 1
                else:
                    break
            half[k, 0], half[k, 1] = px, py
            k += 1
        for j in range(k - 1):
            out[total, 0], out[total, 1] = half[j, 0], half[j, 1]
            total += 1
    return total


def faces_reaching_window(clip, faces, shadow, width, height, zero):
    """``(m,) bool``: the faces ``(m, 3)`` that may cover a pixel centre of the screen box
    of the faces marked ``shadow`` ``(m,) bool`` (with a pixel to spare), every face
    with a corner behind the near plane included; None when a shadow face itself has
    one there (no box to go by).

    ``clip`` ``(n, 4)``: clip-space vertices; pixel coordinates as the rasterizer's
    ``_project`` forms them.  A face that covers a pixel centre has that centre in its
    own box, so a face whose box misses the shadow's cannot hide any of it."""
    clip = np.ascontiguousarray(clip, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    out = np.ones(len(faces), dtype=np.bool_)
    if not np.any(shadow):
        return out
    window = np.array([np.inf, np.inf, -np.inf, -np.inf])
    if not _window(clip, faces, np.ascontiguousarray(shadow, dtype=np.bool_), width, height, zero, window):
        return None
    window += [-1.0, -1.0, 1.0, 1.0]
    # Cohen-Sutherland: a bit per side of the box a vertex is beyond (none for a vertex
    # behind the near plane); a face is out when its corners share a bit.
    code = np.empty(len(clip), dtype=np.uint8)
    jit.set_threads()
    _outcodes(clip, window, width, height, zero, code)
    _reaching(faces, code, out)
    return out


@jit.kernel
def _window(clip, faces, shadow, width, height, zero, window):
    for i in range(len(faces)):
        if not shadow[i]:
            continue
        for j in range(3):
            v = faces[i, j]
            w = clip[v, 3]
            if not (clip[v, 2] + w >= 0 and w > zero):
                return False
            x = (clip[v, 0] / w * 0.5 + 0.5) * width - 0.5
            y = (0.5 - clip[v, 1] / w * 0.5) * height - 0.5
            if not (np.isfinite(x) and np.isfinite(y)):
                return False
            window[0], window[1] = min(window[0], x), min(window[1], y)
            window[2], window[3] = max(window[2], x), max(window[3], y)
    return True


@jit.parallel_kernel
def _outcodes(clip, window, width, height, zero, code):
    for v in jit.prange(len(clip)):
        w = clip[v, 3]
        code[v] = 0
        if not (clip[v, 2] + w >= 0 and w > zero):
            continue  # cut by the near plane: the rasterizer's pieces decide
        x = (clip[v, 0] / w * 0.5 + 0.5) * width - 0.5
        y = (0.5 - clip[v, 1] / w * 0.5) * height - 0.5
        c = 0
        if x < window[0]:
            c |= 1
        if x > window[2]:
            c |= 2
        if y < window[1]:
            c |= 4
        if y > window[3]:
            c |= 8
        code[v] = c  # NaN compares false: no bit, kept


@jit.parallel_kernel
def _reaching(faces, code, out):
    for i in jit.prange(len(faces)):
        out[i] = (code[faces[i, 0]] & code[faces[i, 1]] & code[faces[i, 2]]) == 0


def _n_ids(ids):
    return int(ids.max()) + 1 if ids.size else 0


@jit.kernel
def _balanced(faces, ids, n_ids):
    net = np.zeros(n_ids, np.int32)
    for f in range(len(faces)):
        for j in range(3):
            if faces[f, j] < faces[f, (j + 1) % 3]:
                net[ids[f, j]] += 1
            else:
                net[ids[f, j]] -= 1
    for e in range(n_ids):
        if net[e] != 0:
            return False
    return True


@jit.parallel_kernel
def _sides(faces, coords, eps2, two_sided, out):
    for i in jit.prange(len(faces)):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        x0, y0 = coords[a, 0], coords[a, 1]
        area2 = (coords[b, 0] - x0) * (coords[c, 1] - y0) - (coords[c, 0] - x0) * (coords[b, 1] - y0)
        if area2 > eps2:
            out[i] = 1
        elif two_sided and area2 < -eps2:
            out[i] = -1
        else:
            out[i] = 0


@jit.kernel
def _lit_boundary(faces, ids, n_ids, side):
    """``silhouette._boundary_by_ids`` over the faces of nonzero ``side``: the edges left
    forward (lower vertex first) by ascending id, each as often as it is left over, then
    those left backward.  The net count per id is the one array the size of the mesh's
    edges (int32, touched once: on a dense caster its pages cost more than the sums); a
    second pass over the faces picks up the few ids left over."""
    net = np.zeros(n_ids, np.int32)
    for f in range(len(faces)):
        if side[f] == 0:
            continue
        for j in range(3):
            a, b = faces[f, j], faces[f, (j + 1) % 3]
            if (a < b) == (side[f] > 0):
                net[ids[f, j]] += 1
            else:
                net[ids[f, j]] -= 1
    n_left = 0
    for f in range(len(faces)):
        if side[f] != 0:
            for j in range(3):
                if net[ids[f, j]] != 0:
                    n_left += 1
    left = np.empty(n_left, np.int64)
    pair = np.empty((n_left, 2), np.int64)
    count = np.empty(n_left, np.int64)
    k = 0
    for f in range(len(faces)):
        if side[f] == 0:
            continue
        for j in range(3):
            e = ids[f, j]
            if net[e] != 0:
                a, b = faces[f, j], faces[f, (j + 1) % 3]
                left[k], pair[k, 0], pair[k, 1], count[k] = e, min(a, b), max(a, b), net[e]
                net[e] = 0  # each id once
                k += 1
    left, pair, count = left[:k], pair[:k], count[:k]
    order = np.argsort(left, kind="mergesort")
    n_forward, n_backward = 0, 0
    for i in range(k):
        if count[i] > 0:
            n_forward += count[i]
        else:
            n_backward -= count[i]
    out = np.empty((n_forward + n_backward, 2), np.int64)
    out_ids = np.empty(n_forward + n_backward, np.int64)
    p, q = 0, n_forward
    for i in order:
        for _ in range(count[i]):
            out[p, 0], out[p, 1] = pair[i, 0], pair[i, 1]
            out_ids[p] = left[i]
            p += 1
        for _ in range(-count[i]):
            out[q, 0], out[q, 1] = pair[i, 1], pair[i, 0]
            out_ids[q] = left[i]
            q += 1
    return out, out_ids


@jit.parallel_kernel
def _narrow(faces, side, coords, floor, out):
    """polygon2d._cross of each lit face's shadow against floor times its longest side."""
    for i in jit.prange(len(faces)):
        if side[i] == 0:
            continue
        p, q, r = faces[i, 0], faces[i, 1], faces[i, 2]
        if side[i] < 0:
            p, r = r, p
        ax, ay = coords[p, 0], coords[p, 1]
        bx, by = coords[q, 0], coords[q, 1]
        cx, cy = coords[r, 0], coords[r, 1]
        area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        d0 = (bx - ax) * (bx - ax) + (by - ay) * (by - ay)
        d1 = (cx - bx) * (cx - bx) + (cy - by) * (cy - by)
        d2 = (ax - cx) * (ax - cx) + (ay - cy) * (ay - cy)
        longest = np.sqrt(max(d0, max(d1, d2)))
        out[i] = not (area2 > floor * longest)
