"""The polygon database as the views see it: read once, then drawn from any camera
with as few triangles as give the same mask."""
import numpy as np

from . import scene_read
from .core.raster import rasterize, to_clip
from .masks import _outputs


def face_lit(obj, depsgraph):
    """``(m,) bool``: the ``umbra_lit`` flag of each triangle of a polygon-database object,
    in the order scene_read gives its triangles."""
    mesh = obj.evaluated_get(depsgraph).data
    lit = np.zeros(len(mesh.polygons), dtype=bool)
    mesh.attributes["umbra_lit"].data.foreach_get("value", lit)
    return lit[scene_read.triangle_polygons(mesh)]


class PolygonDbView:
    """The polygon database read once for any number of views.

    Its triangles ``vertices`` ``(n, 3)``, ``faces`` ``(m, 3)``, ``lit`` ``(m,) bool``,
    with two savings for the views.  Flat regions (a ground cut into thousands of
    fragments) are drawn as their outline's few triangles, lit, with only their
    shadowed fragments drawn over them, a hair nearer the camera
    (``addon.core.fragment_mesh.planar_regions``); and for each object whose source was
    closed, ``boxes`` ``(k, 2, 3)`` (of the sources ``box_of`` ``(k,)``) lets a view skip
    its back faces, hidden behind its front faces from any camera outside it."""

    #: How much nearer (in NDC depth, times w) the shadowed fragments over a region's
    #: cover are drawn, so that they win the tie with the cover they lie in.
    BIAS = 1e-7

    def __init__(self, scene, depsgraph):
        from .core.fragment_mesh import planar_regions
        from .operators.polygon_db import DB_KIND
        # Fragments carry their source's ray visibility: those the camera does not see
        # stay out of the view.
        objects = [o for o in _outputs(DB_KIND) if o.name in scene.objects and scene_read.seen_by_camera(o)]
        vertices, faces, object_of = scene_read.merged_triangles(objects, depsgraph)
        # Per triangle: its fragment's polygon, lit flag and source receiver (numbered over
        # all the objects), each read once per object.
        lit, polygons, sources, closed = [], [], [], []
        first_polygon = 0
        for obj in objects:
            mesh = obj.evaluated_get(depsgraph).data
            polygon = scene_read.triangle_polygons(mesh)
            flags = np.zeros(len(mesh.polygons), dtype=bool)
            mesh.attributes["umbra_lit"].data.foreach_get("value", flags)
            source = np.zeros(len(mesh.polygons), dtype=np.int32)
            if "umbra_source" in mesh.attributes:
                mesh.attributes["umbra_source"].data.foreach_get("value", source)
            shut = obj.get("umbra_closed", False)
            shut = [bool(x) for x in shut] if hasattr(shut, "__len__") else [bool(shut)]
            lit.append(flags[polygon])
            polygons.append(polygon + first_polygon)
            sources.append(source[polygon].astype(np.int64) + len(closed))
            closed += shut + [False] * max(int(source.max(initial=0)) + 1 - len(shut), 0)
            first_polygon += len(mesh.polygons)
        lit = np.concatenate(lit) if objects else np.zeros(0, bool)
        polygons = np.concatenate(polygons) if objects else np.zeros(0, np.int64)
        owners = np.concatenate(sources) if objects else np.zeros(0, np.int64)
        # Each closed source's box, all at once.
        closed = np.array(closed, dtype=bool)
        shut = np.flatnonzero(closed[owners]) if len(owners) else np.zeros(0, np.int64)
        low = np.full((len(closed), 3), np.inf)
        high = np.full((len(closed), 3), -np.inf)
        if len(shut):
            corner_owner = np.repeat(owners[shut], 3)
            np.minimum.at(low, corner_owner, vertices[faces[shut].reshape(-1)])
            np.maximum.at(high, corner_owner, vertices[faces[shut].reshape(-1)])
        has_box = np.isfinite(low[:, 0])
        self.box_of = np.flatnonzero(has_box)
        self.boxes = np.stack([low[has_box], high[has_box]], axis=1) if has_box.any() else np.zeros((0, 2, 3))
        cover, cover_owner, covered = planar_regions(vertices, faces, owners, polygons=polygons)
        over = covered & ~lit
        keep = ~covered
        # The shadowed fragments over a cover, in turn, as their own outlines (each
        # shadow on a flat region is a few loops).
        dark = np.flatnonzero(over)
        dark_cover, dark_owner, dark_covered = planar_regions(vertices, faces[dark], owners[dark],
                                                              loops_allowed=64, polygons=polygons[dark])
        over[dark[dark_covered]] = False
        # The shadowed fragments over a cover get their own copies of their vertices,
        # which the view moves nearer.
        used = np.unique(np.concatenate([faces[over].reshape(-1), dark_cover.reshape(-1)]))
        remap = np.full(len(vertices), -1, dtype=np.int64)
        remap[used] = len(vertices) + np.arange(len(used))
        self.vertices = np.concatenate([vertices, vertices[used]])
        self.raised = np.zeros(len(self.vertices), dtype=bool)
        self.raised[len(vertices):] = True
        self.faces = np.concatenate([faces[keep], cover, remap[faces[over]], remap[dark_cover]]).astype(np.int64)
        self.owners = np.concatenate([owners[keep], cover_owner, owners[over], dark_owner])
        self.lit = np.concatenate([lit[keep], np.ones(len(cover), bool),
                                   np.zeros(int(over.sum()) + len(dark_cover), bool)])
        self.fragments = int(len(lit))
        f = self.faces
        self.normals = np.cross(self.vertices[f[:, 1]] - self.vertices[f[:, 0]],
                                self.vertices[f[:, 2]] - self.vertices[f[:, 0]]) if len(f) else np.zeros((0, 3))
        # Each face's plane offset, so that a view's back-face test is one product per face.
        self.offsets = np.einsum("ij,ij->i", self.normals, self.vertices[f[:, 0]]) if len(f) else np.zeros(0)

    def drawn(self, scene, depsgraph):
        """Indices ``(k,) int64`` of the faces a view from the scene camera must draw."""
        cam = scene.camera.evaluated_get(depsgraph)
        matrix = scene_read.matrix_to_numpy(cam.matrix_world)
        eye, forward = matrix[:3, 3], -matrix[:3, 2]
        ortho = cam.data.type == 'ORTHO'
        # A closed source wholly beyond the near plane: no clip opens it, and the eye is
        # outside it.  Its box's eight corners for every box at once.
        pick = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)])
        corners = self.boxes[:, pick, np.arange(3)] if len(self.boxes) else np.zeros((0, 8, 3))
        beyond = np.all((corners - eye) @ forward > cam.data.clip_start * (1.0 + 1e-6), axis=1)
        culled = np.zeros(int(self.owners.max(initial=-1)) + 1, dtype=bool)
        culled[self.box_of[beyond]] = True
        cull = culled[self.owners] if len(self.owners) else np.zeros(0, bool)
        if not cull.any():
            return np.arange(len(self.faces))
        # Of those, the faces turned from the eye (n . (eye - v0) < 0), or from the view
        # direction for an orthographic camera.
        candidates = np.flatnonzero(cull)
        normals = self.normals[candidates]
        away = normals @ -forward < 0 if ortho else normals @ eye < self.offsets[candidates]
        drop = np.zeros(len(self.faces), dtype=bool)
        drop[candidates[away]] = True
        return np.flatnonzero(~drop)


def polygon_db_mask(scene, depsgraph, size=None, view=None):
    """``(h, w) bool``: where the camera sees a shadowed fragment of the polygon database;
    the database is the whole scene here, so a view costs one raster of it (see
    :class:`PolygonDbView` for what it leaves out).  ``view`` is a PolygonDbView to
    reuse across cameras (read here when not given)."""
    view = view or PolygonDbView(scene, depsgraph)
    width, height = size or scene_read.render_size(scene)
    if not len(view.faces):
        return np.zeros((height, width), dtype=bool), {"fragments": 0}
    drawn = view.drawn(scene, depsgraph)
    clip = to_clip(scene_read.camera_matrix(scene, depsgraph, (width, height)), view.vertices)
    clip[view.raised, 2] -= view.BIAS * np.abs(clip[view.raised, 3])
    raster = rasterize(clip, view.faces[drawn], width, height)
    lit = view.lit[drawn]
    return raster.covered & ~lit[np.maximum(raster.face, 0)], {"fragments": view.fragments}
