"""Which objects are closed surfaces the light is outside of, and which way they face.

The polygon database lets a closed object shadow with its light-facing faces alone and
shadows its faces turned from the light without clipping.  Both hold only when the
light is outside the object (a point light inside a closed lamp shade, or on one of its
vertices, sees only back faces, and every ray from it crosses the surface), and "facing"
must mean facing out of the object, whichever way its triangles happen to be wound: a
render shades a surface by where the light is, not by its winding.
"""
import numpy as np

from .geometry import Light
from .silhouette import is_closed
from .tolerance import TOL, Tolerance


def closed_objects(vertices, faces, owners, light: Light, tol: Tolerance = TOL):
    """Per object ``(o,)``: ``closed`` (bool: a closed surface with the light outside it)
    and ``outward`` (float64, +1 where its winding turns its faces out of it, -1 where
    it turns them in; +1 for open objects).

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    owners : (m,) int64
        The object of each face.
    """
    n_objects = int(owners.max()) + 1 if len(owners) else 0
    order = np.argsort(owners, kind="stable")
    bounds = np.searchsorted(owners[order], np.arange(n_objects + 1))
    # Closed as the light sees it: corners at the same point are one, though the mesh
    # keeps them apart (Blender splits a text's caps from its side walls, and any mesh
    # along its sharp edges or UV seams); no ray passes between them.
    points, welded = np.unique(vertices, axis=0, return_inverse=True)
    welded = welded.reshape(-1)[faces]
    closed = np.array([is_closed(welded[order[bounds[o]:bounds[o + 1]]], len(points))
                       for o in range(n_objects)], dtype=bool)
    outward = np.ones(n_objects)
    if not closed.any():
        return closed, outward
    tri = vertices[faces]
    # The signed volume (about the light, or the origin for a sun) tells the winding.
    centre = light.vector if light.kind == "POINT" else tri.reshape(-1, 3).mean(axis=0)
    a, b, c = tri[:, 0] - centre, tri[:, 1] - centre, tri[:, 2] - centre
    triple = np.einsum("ij,ij->i", a, np.cross(b, c))
    volume = np.bincount(owners, weights=triple, minlength=n_objects)
    outward = np.where(closed & (volume < 0), -1.0, 1.0)
    if light.kind == "POINT":
        # The winding number about the light (van Oosterom and Strackee's solid angle
        # of each triangle): 0 outside, +-1 inside, a fraction on the surface.
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        denom = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb \
            + np.einsum("ij,ij->i", b, c) * la
        solid = 2.0 * np.arctan2(triple, denom)
        winding = np.bincount(owners, weights=solid, minlength=n_objects) / (4.0 * np.pi)
        closed &= np.abs(winding) <= tol.winding
    return closed, outward
