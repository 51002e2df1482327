"""The built-in scenes: each built by a function here and saved in blend_scenes/."""
import os

from . import scene_build as sb

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE_DIR = os.path.join(ROOT, "blend_scenes")


def sphere_on_plane():
    """Lesson fig. 1 and 3: a UV sphere over a ground plane, one sun."""
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 12.0)
    sb.uv_sphere(scene, "Sphere", 32, 16, radius=1.0, centre=(0, 0, 1.5))
    sb.sun(scene, "Sun", elevation_deg=45.0, azimuth_deg=-10.0)
    sb.camera(scene, (3.6, -4.4, 3.0), (-0.4, 0.3, 0.9), lens=30.0)
    return scene


def two_polygons():
    """Lesson fig. 4: polygon A above polygon B, A shadowing part of B."""
    scene = sb.empty_scene()
    sb.mesh_object(scene, "Polygon B", [[-3, -2, 0], [3, -2, 0], [3, 2, 0], [-3, 2, 0]], [[0, 1, 2, 3]])
    sb.mesh_object(scene, "Polygon A", [[-1.5, -0.8, 1.2], [0.6, -1.0, 1.0], [0.9, 0.9, 1.4], [-1.2, 0.7, 1.3]],
                   [[0, 1, 2, 3]])
    sb.sun(scene, "Sun", elevation_deg=55.0, azimuth_deg=-20.0)
    sb.camera(scene, (0.5, -6.0, 5.0), (0.0, 0.2, 0.2), lens=32.0)
    return scene


def occluders():
    """Overlapping casters, one concave (a torus), over a ground and a back wall, one point light."""
    import bpy
    scene = sb.empty_scene()
    sb.plane(scene, "Ground", 12.0)
    sb.mesh_object(scene, "Back Wall", [[-6, 3, 0], [6, 3, 0], [6, 3, 6], [-6, 3, 6]], [[0, 1, 2, 3]])
    bpy.ops.mesh.primitive_cube_add(size=1.2, location=(-1.4, 0.4, 0.9), rotation=(0.3, 0.2, 0.6))
    bpy.context.active_object.name = "Box"
    sb.uv_sphere(scene, "Ball", 32, 16, radius=0.65, centre=(-0.6, -0.4, 1.7))
    bpy.ops.mesh.primitive_torus_add(major_radius=0.8, minor_radius=0.25, major_segments=32, minor_segments=12,
                                     location=(1.3, 0.2, 1.1), rotation=(1.1, 0.3, 0.0))
    bpy.context.active_object.name = "Ring"
    bpy.ops.mesh.primitive_cone_add(vertices=16, radius1=0.5, depth=1.4, location=(0.4, 1.4, 0.7))
    bpy.context.active_object.name = "Cone"
    for obj in scene.objects:
        obj.select_set(False)
    sb.point_light(scene, "Lamp", (1.2, -2.8, 4.6), power=1500.0)
    sb.camera(scene, (0.4, -4.6, 2.6), (0.0, 0.6, 0.9), lens=26.0)
    return scene


BUILTIN = {
    "sphere_on_plane": sphere_on_plane,
    "two_polygons": two_polygons,
    "occluders": occluders,
}


def path_of(name):
    return os.path.join(SCENE_DIR, f"{name}.blend")


def build(names=None, if_missing=False):
    """Build and save the built-in scenes; returns the paths written."""
    import bpy
    os.makedirs(SCENE_DIR, exist_ok=True)
    written = []
    for name in names or BUILTIN:
        path = path_of(name)
        if if_missing and os.path.exists(path):
            continue
        BUILTIN[name]()
        bpy.ops.wm.save_as_mainfile(filepath=path, compress=True, check_existing=False)
        written.append(path)
    return written


def load(scene):
    """Open a built-in scene by name (building it if needed) or a .blend path; returns its name."""
    import bpy
    if scene in BUILTIN:
        path = path_of(scene)
        if not os.path.exists(path):
            build([scene])
        name = scene
    elif os.path.isfile(scene):
        path, name = scene, os.path.splitext(os.path.basename(scene))[0]
    else:
        from addon.core.errors import UmbraError
        raise UmbraError(f"Unknown scene '{scene}': give a .blend path or one of {', '.join(BUILTIN)}.")
    bpy.ops.wm.open_mainfile(filepath=path)
    return name
