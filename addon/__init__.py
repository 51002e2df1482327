"""Umbra: the classic shadow and texture-mapping algorithms as a Blender add-on.

bpy is imported only inside :func:`register` and :func:`unregister`, so that
``addon.core`` (pure numpy) can be imported and tested without Blender.
"""


def register():
    from . import registration
    registration.register()


def unregister():
    from . import registration
    registration.unregister()
