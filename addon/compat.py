"""Everything that differs between the Blender releases Umbra runs on (4.2 LTS, 4.5 LTS, 5.0).

The rest of the add-on and the pipeline call these instead of testing versions themselves;
docs/blender-versions.md says where each difference was seen.  Where it can, a helper tests
for the feature rather than the version number, so a point release that back-ports or drops
something still gets the right branch.
"""
import bpy

#: The running release, ``(major, minor, patch)``.
VERSION = tuple(bpy.app.version[:3])

#: The running release as a folder name (``"4.5.17"``): built-in scenes are built per release,
#: since a .blend saved by 5.0 is "not a blend file" to 4.2.
RELEASE = ".".join(str(n) for n in VERSION)


def _engines():
    return {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}


#: EEVEE's engine id: 'BLENDER_EEVEE_NEXT' in 4.2 to 4.5 (the rewrite's interim name),
#: 'BLENDER_EEVEE' again from 5.0.
EEVEE = 'BLENDER_EEVEE_NEXT' if 'BLENDER_EEVEE_NEXT' in _engines() else 'BLENDER_EEVEE'


def node_tree(owner):
    """The shader node tree of a Material or World, switching its nodes on where needed.

    Before 5.0 a new material or world has ``use_nodes = False`` and no ``node_tree``; 5.0
    always has nodes and deprecates ``use_nodes``, so it is only touched where it is off.
    Switching nodes on gives the usual defaults (Principled BSDF, or Background).
    """
    if owner.node_tree is None:
        owner.use_nodes = True
    return owner.node_tree


def terminator_offset(obj):
    """Cycles' shadow terminator geometry offset of ``obj`` (0.1 by default).

    4.5 made it an Object setting (``Object.shadow_terminator_geometry_offset``); in 4.2 it
    lives in the Cycles add-on's object settings (``obj.cycles``).
    """
    if hasattr(obj, "shadow_terminator_geometry_offset"):
        return obj.shadow_terminator_geometry_offset
    return obj.cycles.shadow_terminator_geometry_offset


def set_terminator_offset(obj, value):
    if hasattr(obj, "shadow_terminator_geometry_offset"):
        obj.shadow_terminator_geometry_offset = value
    else:
        obj.cycles.shadow_terminator_geometry_offset = value


def copy_cycles_object_settings(source, target):
    """Copy what Cycles reads from an object's add-on settings before 4.5 (the terminator
    offsets, which 4.5 moved onto the Object itself) from ``source`` to ``target``."""
    if hasattr(source, "shadow_terminator_geometry_offset") or not hasattr(source, "cycles"):
        return
    for name in ("shadow_terminator_geometry_offset", "shadow_terminator_offset"):
        if hasattr(source.cycles, name):
            setattr(target.cycles, name, getattr(source.cycles, name))


def unregister_at_exit(unregister):
    """In a bpy-module process (``import bpy`` from Python), let bpy shut down cleanly.

    Why: bpy shuts Blender down (``WM_exit``) only when its module object is freed, at
    interpreter teardown.  Blender keeps the functions it calls back (a property's poll,
    a panel's draw) after an add-on is unregistered, and their globals hold ``bpy``, so the
    module is never freed; the C++ static destructors then run with Blender still up.
    On 4.2 the space types' destructor calls back into a finalized Python: segmentation
    fault.  On 4.5 the audio device's delayed-close thread was never stopped, and the
    destructor of its state (blenkernel/intern/sound.cc, ``GlobalState``) destroys the
    condition variable the thread waits on: ``pthread_cond_destroy`` blocks for ever, with
    no CPU time.  (5.0's destructor stops the thread itself, Blender #146640.)

    So at exit, before the module teardown: unregister, and drop the module-level
    references to ``bpy`` of every module that is not Blender's own (this package, the
    script or test modules that use it), so that nothing outside Blender keeps the module
    alive.  A full Blender (non-empty ``bpy.app.binary_path``) disables add-ons and exits
    by itself.
    """
    if bpy.app.binary_path or _at_exit:
        return
    import atexit
    import os
    import sys
    import types
    blender_python = os.path.abspath(bpy.utils.resource_path('LOCAL'))  # Blender's own scripts

    def _release(bpy=bpy):
        if hasattr(bpy.types.Scene, "umbra"):
            unregister()
        for name, module in list(sys.modules.items()):
            where = getattr(module, "__file__", None) or ""
            if not isinstance(module, types.ModuleType) or name.startswith(("bpy", "_bpy")) or \
                    os.path.abspath(where).startswith(blender_python + os.sep):
                continue
            for key, value in list(vars(module).items()):
                if value is bpy:
                    delattr(module, key)

    _at_exit.append(_release)
    atexit.register(_release)


_at_exit = []
