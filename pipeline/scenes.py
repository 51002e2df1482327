"""The built-in scenes: each built by a function here and saved in blend_scenes/<release>/.

They are built by the running Blender release at set-up (``make scenes``) rather than kept
in git: a .blend saved by 5.0 is "not a blend file" to 4.2, and each release gets the scene
its own code builds.  A source stamp beside each file rebuilds it when the code that builds
it changes.
"""
import hashlib
import inspect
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


def textured():
    """Two-part texture mapping (lesson section 1.4): a sphere, a cylinder, a cube and a
    non-convex Suzanne on a floor, a camera, and an equirectangular environment image made here."""
    import bpy
    import numpy as np
    scene = sb.empty_scene()
    sb.plane(scene, "Floor", 10.0)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.9, location=(-1.5, 0.0, 1.0))
    bpy.ops.object.shade_smooth()
    bpy.context.active_object.name = "Sphere"
    bpy.ops.mesh.primitive_cylinder_add(vertices=32, radius=0.7, depth=1.8, location=(0.5, 1.2, 0.9))
    bpy.context.active_object.name = "Cylinder"
    bpy.ops.mesh.primitive_cube_add(size=1.3, location=(1.6, -0.8, 0.65), rotation=(0.0, 0.0, 0.5))
    bpy.context.active_object.name = "Cube"
    bpy.ops.mesh.primitive_monkey_add(size=1.3, location=(-0.2, -1.4, 1.0), rotation=(0.3, 0.0, -0.4))
    bpy.ops.object.shade_smooth()
    bpy.context.active_object.name = "Suzanne"
    for obj in scene.objects:
        obj.select_set(False)
    sb.camera(scene, (0.0, -7.0, 4.0), (0.0, 0.0, 0.9), lens=32.0)
    # An equirectangular environment: sky above, ground below, a meridian stripe and a
    # grid so that a reflection's orientation can be read.
    h, w = 256, 512
    v, u = np.mgrid[0:h, 0:w]
    lat = (v + 0.5) / h
    sky = np.stack([0.3 + 0.5 * lat, 0.5 + 0.4 * lat, np.full_like(lat, 0.95)], -1)
    ground = np.stack([0.35 * np.ones_like(lat), 0.25 * np.ones_like(lat), 0.15 * np.ones_like(lat)], -1)
    rgb = np.where((lat > 0.5)[..., None], sky, ground)
    grid = ((u % 32) < 2) | ((v % 32) < 2)
    rgb[grid] *= 0.4
    rgb[(u > w * 0.49) & (u < w * 0.51)] = (0.9, 0.1, 0.1)
    image = bpy.data.images.new("Umbra Environment", w, h, float_buffer=True)
    image.pixels.foreach_set(np.concatenate([rgb, np.ones((h, w, 1))], -1).astype(np.float32).ravel())
    image.pack()
    world = bpy.data.worlds.new("Umbra Environment")
    scene.world = world
    from addon import compat
    tree = compat.node_tree(world)
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    tree.links.new(env.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    sb.sun(scene, "Sun", 50.0, -30.0)
    return scene


BUILTIN = {
    "sphere_on_plane": sphere_on_plane,
    "two_polygons": two_polygons,
    "occluders": occluders,
    "textured": textured,
}


def release_dir():
    """blend_scenes/<running release>/, e.g. blend_scenes/4.5.17."""
    from addon.compat import RELEASE
    return os.path.join(SCENE_DIR, RELEASE)


def path_of(name):
    return os.path.join(release_dir(), f"{name}.blend")


def _source_stamp(name):
    """A hash of the code that builds scene ``name``: its function and the builders."""
    text = inspect.getsource(BUILTIN[name]) + inspect.getsource(sb)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def is_current(name):
    """Whether scene ``name`` is built for this release from the code as it is now."""
    try:
        with open(path_of(name) + ".source") as f:
            return os.path.exists(path_of(name)) and f.read().strip() == _source_stamp(name)
    except OSError:
        return False


def build(names=None, if_missing=False):
    """Build and save the built-in scenes for the running release; returns the paths
    written.  ``if_missing`` skips those already built from the current code."""
    import bpy
    os.makedirs(release_dir(), exist_ok=True)
    written = []
    for name in names or BUILTIN:
        path = path_of(name)
        if if_missing and is_current(name):
            continue
        BUILTIN[name]()
        bpy.ops.wm.save_as_mainfile(filepath=path, compress=True, check_existing=False)
        if os.path.exists(path + "1"):
            os.remove(path + "1")  # Blender's backup of the file it replaced
        with open(path + ".source", "w") as f:
            f.write(_source_stamp(name) + "\n")
        written.append(path)
    return written


def load(scene):
    """Open a built-in scene by name (building it if needed) or a .blend path; returns its name."""
    import bpy
    if scene in BUILTIN:
        path = path_of(scene)
        if not is_current(scene):
            build([scene])
        name = scene
    elif os.path.isfile(scene):
        path, name = scene, os.path.splitext(os.path.basename(scene))[0]
    else:
        from addon.core.errors import UmbraError
        raise UmbraError(f"Unknown scene '{scene}': give a .blend path or one of {', '.join(BUILTIN)}.")
    try:
        bpy.ops.wm.open_mainfile(filepath=path)
    except RuntimeError as err:
        # A corrupt or truncated file: Blender's own words, without its traceback.
        from addon.core.errors import UmbraError
        detail = str(err).removeprefix("Error: ").strip().splitlines()
        raise UmbraError(f"Cannot open '{path}' as a .blend file ({detail[0] if detail else 'unreadable'}): "
                         "is it truncated or not a Blender file?") from err
    return name
