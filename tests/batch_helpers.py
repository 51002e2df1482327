"""A scene of every kind of object the scene readers meet (tests of addon.scene_batch and
of the batched volume build)."""
import numpy as np

from pipeline import scene_build as sb


def mixed_objects(bpy, scene):
    """Objects of every kind the readers meet; returns the rendered meshes."""
    rng = np.random.default_rng(4)
    v, f = sb.uv_sphere_arrays(8, 5, 0.4)
    objects = []
    for k in range(12):  # plain triangle meshes, each its own
        obj = sb.mesh_object(scene, f"Tri.{k}", v + rng.uniform(-3, 3, 3), f)
        obj.rotation_euler = tuple(rng.uniform(-1, 1, 3))
        objects.append(obj)
    bpy.ops.mesh.primitive_cube_add(size=0.7, location=(1, 2, 0.5))  # quads
    cube = bpy.context.active_object
    cube.scale = (1.0, -2.0, 0.5)  # mirrored
    bpy.ops.mesh.primitive_monkey_add(location=(-2, 0, 1))  # triangles and quads
    monkey = bpy.context.active_object
    for k in range(3):  # one mesh, three objects, one mirrored, one parented
        twin = bpy.data.objects.new(f"Twin.{k}", monkey.data)
        scene.collection.objects.link(twin)
        twin.location = (k, -2.0, 1.0)
        if k == 1:
            twin.scale = (-1.0, 1.0, 1.0)
        if k == 2:
            twin.parent = cube
    bpy.ops.mesh.primitive_cylinder_add(vertices=9, location=(0, 3, 1))  # n-gon caps
    bpy.ops.mesh.primitive_ico_sphere_add(location=(2, -3, 1))
    ico = bpy.context.active_object
    subsurf = ico.modifiers.new("Subsurf", 'SUBSURF')  # a modifier: evaluated mesh
    subsurf.levels = subsurf.render_levels = 1  # (as a render evaluates it)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=6, ring_count=4, location=(3, 3, 1))
    keyed = bpy.context.active_object
    keyed.shape_key_add(name="Basis")
    keyed.shape_key_add(name="Key").value = 0.5
    keyed.data.shape_keys.key_blocks["Key"].data[0].co = (0.0, 0.0, 2.0)
    constrained = sb.mesh_object(scene, "Constrained", v, f)
    constrained.constraints.new('COPY_LOCATION').target = ico
    group = bpy.data.collections.new("Group")
    group.objects.link(sb.mesh_object(scene, "InGroup", v, f))
    scene.collection.objects.unlink(group.objects[0])
    inst = bpy.data.objects.new("Instancer", None)
    inst.instance_type, inst.instance_collection = 'COLLECTION', group
    inst.location = (-3, -3, 0)
    scene.collection.objects.link(inst)
    bpy.context.view_layer.update()
    from addon import scene_read
    return scene_read.render_meshes(scene)
