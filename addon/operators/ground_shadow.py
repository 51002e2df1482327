"""``umbra.ground_shadow``: every caster's shadow on a plane through the projection matrix,
in one mesh whose faces name their caster (docs/ground-many.md)."""
import bpy

from .common import NO_LIGHT, InputsPollMixin, as_rendered, per_caster, progress_line

SHADOW_COLLECTION = "Umbra Shadows"
SHADOW_KIND = "ground_shadow"
#: The one output object (and its mesh) holding every caster's shadow.
SHADOW_OBJECT = "Umbra Shadows"


def ground_inputs(context):
    """``(light, ground, casters, problem)`` for the ground-shadow method.

    ``problem`` is a sentence for the user when something is missing, else "".
    Shared by the operator's poll and by the pipeline, which reports it as the reason
    a scene is unsupported.
    """
    from .. import scene_read
    scene = context.scene
    light = scene_read.chosen_light(scene)
    if light is None:
        return None, None, [], NO_LIGHT
    depsgraph = context.evaluated_depsgraph_get()
    ground = _ground(scene, depsgraph)
    if ground is None:
        return light, None, [], "No ground: pick a flat mesh as Ground in the Umbra panel"
    casters = scene_read.chosen_casters(context, ground)
    if not casters:
        return light, ground, [], "No caster: select meshes or add meshes besides the ground"
    return light, ground, casters, ""


def _ground(scene, depsgraph):
    """The chosen ground.  Inside a ``scene_read.reading_once`` block (a build and its
    mask, where nothing changes the meshes) the default ground, found by testing every
    rendered mesh for flatness, is searched for once, not again by each poll and run."""
    from .. import scene_read
    store = scene_read.reading_once._store
    chosen = scene.umbra.ground
    if store is None or (chosen is not None and chosen.name in scene.objects):
        return scene_read.chosen_ground(scene, depsgraph)
    key = ("default ground", scene.as_pointer())
    if key not in store:
        from ..core.ground_batch import could_be_flat
        # The block reads every mesh once for all (the build and the mask read them
        # too): one test over all of them rules out the meshes that are not flat, and
        # only the rest get the ground search's own test, one by one.
        meshes = [o for o in scene_read.render_meshes(scene) if o.type == 'MESH' and len(o.data.polygons)]
        maybe = could_be_flat([scene_read.world_triangles(o, depsgraph) for o in meshes])
        found = scene_read.chosen_ground(scene, depsgraph, {o.name for o, m in zip(meshes, maybe) if m})
        store[key] = None if found is None else found.name
    return None if store[key] is None else scene.objects.get(store[key])


def scene_lift(scene, depsgraph, offset, known=()):
    """The ground shadows' height above the ground: ``offset``, held to a small share of
    the scene's extent (addon.core.ground_shadow.shadow_lift).  ``known``, point arrays
    ``(n, 3)`` already read (the ground's and the casters' vertices): every object's box
    holds its vertices, so when these alone leave ``offset`` as it is, the scene's boxes
    do too, and reading them (a Python call per object) is spared."""
    import numpy as np

    from .. import scene_read
    from ..core.ground_shadow import shadow_lift
    from ..core.ground_kernels import box
    # The known points' box from each array's own (one pass each, no joined copy).
    corners = [c for k in known if len(k) for c in box(np.asarray(k, dtype=np.float64).reshape(-1, 3))[:2]]
    if corners and shadow_lift(offset, np.array(corners)) == max(offset, 0.0):
        return float(max(offset, 0.0))
    boxes = list(scene_read.scene_boxes(scene, depsgraph).values())
    return shadow_lift(offset, np.concatenate(boxes) if boxes else np.zeros((0, 3)))


class UMBRA_OT_ground_shadow(InputsPollMixin, bpy.types.Operator):
    """Project the casters onto the ground through the homogeneous shadow matrix"""

    bl_idname = "umbra.ground_shadow"
    bl_label = "Ground Shadows"
    bl_options = {'REGISTER', 'UNDO'}

    @staticmethod
    def problem(context):
        return ground_inputs(context)[3]

    @as_rendered
    def execute(self, context):
        import time

        import numpy as np

        from .. import scene_read
        from ..core.errors import UmbraError
        from ..core.ground_batch import ground_shadows
        from ..core.polygon2d import convex_hull

        settings = context.scene.umbra
        light_obj, ground, casters, problem = ground_inputs(context)
        if problem:
            self.report({'ERROR'}, problem)
            return {'CANCELLED'}
        depsgraph = context.evaluated_depsgraph_get()
        try:
            light = scene_read.light_of(light_obj, depsgraph)
            plane, ground_points = scene_read.ground_plane(ground, depsgraph)
            hull = convex_hull(plane.to_2d(ground_points)) if settings.clip_to_ground else None
            parts = [p for _, p in per_caster(context, casters, lambda c: scene_read.world_mesh(c, depsgraph))]
            lift = scene_lift(context.scene, depsgraph, settings.shadow_offset, [ground_points] + [p[0] for p in parts])
            started = time.perf_counter()
            # Every caster projected and outlined in one pass (addon.core.ground_batch).
            built = ground_shadows(parts, plane, light, names=[c.name for c in casters], lift=lift,
                                   horizon_limit_deg=np.degrees(settings.horizon_limit), ground_hull=hull)
            _stage(f"ground shadows: {len(casters)} caster(s) projected", started)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}

        started = time.perf_counter()
        write_shadows(context.scene, casters, built, tuple(settings.shadow_color))
        _stage(f"ground shadows: {built.mesh.n_faces} polygon(s) written", started)
        n_caster = sum(len(c.data.polygons) if c.type == 'MESH' else int(n)
                       for c, n in zip(casters, built.caster_faces))
        modes = {m if m == "outline" else f"faces ({r})" for m, r in zip(built.modes, built.reasons) if m != "empty"}
        how = "; ".join(sorted(modes)) or "no shadow falls on the ground"
        capped = f"; offset held to {lift:.3g} for a scene this small" if lift < settings.shadow_offset else ""
        self.report({'INFO'}, f"Ground shadows of {len(casters)} caster(s) on '{ground.name}': "
                              f"{built.mesh.n_faces} shadow polygon(s) for {n_caster} caster polygon(s); {how}{capped}")
        return {'FINISHED'}


def _stage(what, started):
    """A progress line for a stage that took over a second."""
    import time
    seconds = time.perf_counter() - started
    if seconds > 1.0:
        progress_line(what, seconds)


def write_shadows(scene, casters, built, color):
    """Replace the ground shadows with one mesh object, SHADOW_OBJECT, in the collection
    SHADOW_COLLECTION: every caster's shadow polygons, each face's integer attribute
    ``umbra_source`` an index into the mesh's ``umbra_sources`` list of caster names.
    Written in one go and the earlier outputs removed in one ``batch_remove``, so a run
    costs the same however many casters the scene and its history hold.  No object is
    made when no shadow falls on the ground."""
    from .. import mesh_write
    collection = mesh_write.output_collection(scene, SHADOW_COLLECTION)
    # Each run replaces the last one whole, per-caster objects of older files included,
    # in the same object when there is one: a new object costs a rebuild of the whole
    # scene's dependency graph (as for the volumes).
    reuse = mesh_write.reusable_output(collection, SHADOW_KIND, SHADOW_OBJECT) if built.mesh.n_faces else None
    mesh_write.remove_outputs(collection, SHADOW_KIND, keep=reuse)
    if built.mesh.n_faces == 0:
        return None
    material = mesh_write.dark_material("Umbra Shadow", color)
    data = mesh_write.sourced_polygon_mesh(SHADOW_OBJECT, built.mesh, built.source, [c.name for c in casters],
                                           into=None if reuse is None else reuse.data)
    if reuse is None:
        return mesh_write.link_output(collection, SHADOW_OBJECT, data, SHADOW_KIND, "", material)
    if list(data.materials) != [material]:
        data.materials.clear()
        data.materials.append(material)
    return reuse
