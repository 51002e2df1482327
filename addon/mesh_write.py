"""Writing Umbra's results back into Blender: meshes, collections, materials, images."""
import numpy as np


def output_collection(scene, name):
    """The collection ``name`` linked under the scene's master collection (created if missing)."""
    import bpy
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def remove_outputs(collection, kind, sources=None):
    """Delete the objects of ``kind`` in ``collection`` (for the given source names, or all),
    and those whose source object no longer exists; their meshes go with them."""
    import bpy
    for obj in list(collection.objects):
        if obj.get("umbra_kind") != kind:
            continue
        source = obj.get("umbra_source", "")
        if sources is None or source in sources or source not in bpy.data.objects:
            mesh = obj.data
            bpy.data.objects.remove(obj)
            if mesh is not None and mesh.users == 0:
                bpy.data.meshes.remove(mesh)


def polygon_mesh(name, mesh, validate=True):
    """A new Mesh datablock from an ``addon.core.ground_shadow.PolygonMesh``.

    ``validate=False`` keeps repeated faces, which a shadow volume's count needs.
    """
    import bpy
    data = bpy.data.meshes.new(name)
    data.vertices.add(len(mesh.vertices))
    data.loops.add(len(mesh.corners))
    data.polygons.add(mesh.n_faces)
    data.vertices.foreach_set("co", np.ascontiguousarray(mesh.vertices, dtype=np.float32).ravel())
    data.loops.foreach_set("vertex_index", np.ascontiguousarray(mesh.corners, dtype=np.int32))
    sizes = np.asarray(mesh.sizes, dtype=np.int64)
    starts = (np.cumsum(sizes) - sizes).astype(np.int32)
    data.polygons.foreach_set("loop_start", starts)
    data.update(calc_edges=True)
    if validate:
        data.validate(clean_customdata=False)
    return data


def point_attribute(data, name, kind, values):
    """Store ``values`` as a POINT attribute ``name`` ('FLOAT' or 'FLOAT_VECTOR') of ``data``."""
    attr = data.attributes.get(name) or data.attributes.new(name, kind, 'POINT')
    attr.data.foreach_set("vector" if kind == 'FLOAT_VECTOR' else "value",
                          np.ascontiguousarray(values, dtype=np.float32).ravel())


def dark_material(name, color):
    """A diffuse material ``name`` of ``color`` (RGBA), created or updated."""
    import bpy
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = color
    from . import compat
    bsdf = compat.node_tree(mat).nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = color
        bsdf.inputs["Roughness"].default_value = 1.0
    return mat


def link_output(collection, name, data, kind, source, material=None):
    """A new object for ``data`` in ``collection``, tagged as an Umbra output of ``source``."""
    import bpy
    obj = bpy.data.objects.new(name, data)
    obj["umbra_kind"] = kind
    obj["umbra_source"] = source
    if material is not None:
        data.materials.append(material)
    # Umbra's outputs stand for shadows; they must not cast shadows of their own.
    obj.visible_shadow = False
    collection.objects.link(obj)
    return obj


def grey_image(name, grey):
    """Write ``grey`` ``(h, w)`` in [0, 1] (top row first) into the float image ``name``,
    created, or replaced when its size differs."""
    import bpy
    height, width = grey.shape
    image = bpy.data.images.get(name)
    if image is not None and tuple(image.size) != (width, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=False, float_buffer=True)
    rgba = np.empty((height, width, 4), dtype=np.float32)
    rgba[..., :3] = np.asarray(grey, dtype=np.float32)[::-1, :, None]  # Blender's rows run bottom-up
    rgba[..., 3] = 1.0
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    return image
