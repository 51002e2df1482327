"""An architectural interior with thin mouldings, made in code: a courtyard (atrium)
ringed by an arcade of columns and arches, its walls carrying cornices, string courses
and thin mouldings, lit by a high sun.  The scene where a shadow map's texel size shows:
the mouldings are a few centimetres thick in a 16 m court."""
import numpy as np

from . import scene_build as sb


def _box(lo, hi):
    """``(vertices (8, 3), quads (6, 4))`` of the axis-aligned box ``lo``..``hi``, outward."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array([[x, y, z] for z in (z0, z1) for y in (y0, y1) for x in (x0, x1)], dtype=np.float64)
    quads = np.array([[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]])
    return v, quads


def _arch(x0, x1, y0, y1, spring, segments=8):
    """A round arch between columns at x0 and x1 (depth y0..y1, springing at ``spring``)
    as ``segments`` voussoir boxes along the half circle, with a spandrel block above."""
    parts = []
    radius, cx = 0.5 * (x1 - x0), 0.5 * (x0 + x1)
    angles = np.linspace(np.pi, 0.0, segments + 1)
    for a0, a1 in zip(angles[:-1], angles[1:]):
        xa, xb = cx + radius * np.cos(a0), cx + radius * np.cos(a1)
        za, zb = spring + radius * np.sin(a0), spring + radius * np.sin(a1)
        lo = (min(xa, xb), y0, min(za, zb))
        hi = (max(xa, xb), y1, spring + radius + 0.35)
        parts.append(_box(lo, hi))
    return parts


def _side(length, depth, height, bays):
    """One side of the court along x (centred, y from 0 inwards to -depth): a back wall,
    an arcade of ``bays`` arches in front, a cornice, string courses and mouldings."""
    parts = []
    half = length / 2.0
    # The back wall, and a thin base moulding and dado rail on it.
    parts.append(_box((-half, 0.0, 0.0), (half, 0.3, height)))
    for z, t, out in ((0.15, 0.06, 0.05), (1.0, 0.04, 0.04), (2.6, 0.05, 0.06)):
        parts.append(_box((-half, -out, z), (half, 0.0, z + t)))
    # The arcade in front of the wall: square columns with capitals, arches, an entablature.
    column, spring = 0.36, 2.4
    xs = np.linspace(-half + 0.4, half - 0.4, bays + 1)
    y0, y1 = -depth, -depth + column
    for x in xs:
        parts.append(_box((x - column / 2, y0, 0.0), (x + column / 2, y1, spring)))
        parts.append(_box((x - column / 2 - 0.06, y0 - 0.06, spring - 0.12), (x + column / 2 + 0.06, y1 + 0.06, spring)))
    for a, b in zip(xs[:-1], xs[1:]):
        parts += _arch(a + column / 2, b - column / 2, y0, y1, spring)
    top = spring + 0.5 * (xs[1] - xs[0] - column) + 0.35
    # The gallery's ceiling between arcade and wall.
    parts.append(_box((-half, y0, top), (half, 0.0, top + 0.15)))
    # String course and a thin moulding along the arcade's face, a cornice above.
    parts.append(_box((-half, y0 - 0.08, top), (half, y0, top + 0.08)))
    parts.append(_box((-half, y0 - 0.04, top - 0.25), (half, y0, top - 0.22)))
    parts.append(_box((-half, y0 - 0.3, height - 0.15), (half, 0.3, height)))
    parts.append(_box((-half, y0 - 0.18, height - 0.3), (half, y0, height - 0.26)))
    # Dentils: a row of small blocks under the cornice and under the string course,
    # 5 cm wide every 15 cm, whose shadows are a few centimetres across.
    for z, face in ((height - 0.3, y0 - 0.18), (top, y0 - 0.08)):
        for x in np.arange(-half + 0.1, half - 0.1, 0.15):
            parts.append(_box((x, face - 0.07, z - 0.08), (x + 0.05, face, z)))
    # Upper storey wall over the arcade, with pilaster strips.
    parts.append(_box((-half, y0, top + 0.15), (half, y0 + 0.2, height - 0.15)))
    for x in xs:
        parts.append(_box((x - 0.1, y0 - 0.07, top + 0.15), (x + 0.1, y0, height - 0.3)))
    return sb.merged_arrays(parts)


def _placed(vertices, turns, offset):
    """Turn ``vertices`` by ``turns`` quarter turns about z, then move by ``offset``."""
    v = vertices.copy()
    for _ in range(turns % 4):
        v = np.column_stack([-v[:, 1], v[:, 0], v[:, 2]])
    return v + np.asarray(offset, dtype=np.float64)


def atrium(size=(384, 384), court=16.0, height=7.0, bays=6, elevation=68.0, azimuth=35.0, close=False):
    """Build the interior in a fresh scene and return it: a floor, four arcaded sides
    (one object each, as a model's parts would be), a high sun, a camera in the court
    looking at a corner where the arcades' and mouldings' shadows fall (``close``: a
    camera nearer the north arcade's mouldings and dentils)."""
    scene = sb.empty_scene()
    half = court / 2.0
    sb.plane(scene, "Floor", court + 1.0)
    v, f = _side(court, 2.4, height, bays)
    for k, name in enumerate(("North", "West", "South", "East")):
        # Each side's wall face is y = 0, turned to face the court's centre.
        obj = sb.mesh_object(scene, f"Arcade {name}", _placed(v, k, _placed(np.array([[0.0, half, 0.0]]), k, 0)[0]), f)
        # Masonry is flat-shaded: no smooth normals bent round the boxes' corners.
        obj.data.shade_flat()
    sb.sun(scene, "Sun", elevation, azimuth)
    k = court / 16.0
    if close:
        # In the court, looking up at the sunlit south arcade's string course and
        # cornice with their dentils.
        sb.camera(scene, (1.5 * k, 2.0 * k, 2.5), (-0.5 * k, 2.4 - half, height - 2.0), lens=30.0, size=size)
    else:
        sb.camera(scene, (-3.0 * k, -4.0 * k, 1.7), (2.5 * k, 4.0 * k, 2.4), lens=22.0, size=size)
    return scene
