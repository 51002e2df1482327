"""The one place where Umbra's epsilons live."""
from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerance:
    """Epsilons shared by every algorithm.

    Lengths are relative to the size of the geometry at hand unless the name says
    otherwise, so that a scene in millimetres behaves like one in kilometres.
    """

    #: Below this, a length or a determinant counts as zero (relative).
    zero: float = 1e-12
    #: A mesh is planar when no vertex is farther than this from its fitted plane (relative).
    planar: float = 1e-5
    #: A face is edge-on to the light when |cos| of its normal to the light is below this.
    facing: float = 1e-9
    #: Points closer than this to a clip plane count as on it (relative).
    clip: float = 1e-9
    #: A polygon with less area than this (relative to its bounding box) is a sliver.
    sliver_area: float = 1e-12
    #: A cut fragment with less area than this fraction of its receiver's is a sliver:
    #: the polygon database merges it into the fragment beside it instead of emitting it.
    fragment_area: float = 1e-7
    #: Tolerance of the rasterizer's inside test, in units of the doubled triangle area.
    raster_edge: float = 1e-9
    #: NDC depths closer than this count as the same surface (a shadow volume's near cap
    #: on the caster that made it, for instance).
    depth: float = 1e-9
    #: Corners of cut fragments closer than this (relative to the scene's extent) are
    #: one vertex, so the fragments' mesh shares vertices along its cuts.
    weld: float = 1e-9
    #: A light whose winding number about a closed object is above this is inside it or
    #: on its surface (outside it is 0 up to rounding, on a face 1/2, at a vertex its
    #: solid angle over 4 pi).
    winding: float = 1e-6
    #: A polygon corner whose edges' directions differ by less than this (their cross
    #: product over their lengths) is flat: a triangle on it would have no area.
    flat_corner: float = 1e-6
    #: A ground shadow floats at most this far above its ground (relative to the scene's
    #: extent), whatever offset is asked: a scene modelled in millimetres must not see its
    #: shadows float over its casters.
    lift: float = 1e-3
    #: A point of a unit sphere or cylinder (or a direction) closer than this to its
    #: axis is on the axis, a pole with no angle of its own: float32 vertices put a
    #: sphere's pole about 1e-8 off the axis once they are centred, far more than a
    #: relative 1e-9 (the squared 1e-18 of the old test) allows.
    axis: float = 1e-5
    #: A written mesh's corner whose two edges turn by less than this (the sine of the
    #: angle) is straight: a triangle with one has no area, and an n-gon with one is
    #: triangulated by Umbra, since a viewer's own triangulation would give it triangles
    #: of no area (addon.mesh_write.clean_polygons).
    straight: float = 1e-6


TOL = Tolerance()
