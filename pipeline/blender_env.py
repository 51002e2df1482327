"""Getting a bpy process ready: the repo on sys.path and the add-on registered once."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def ensure_addon():
    """Register Umbra in this bpy process unless it already is."""
    import bpy
    if ROOT not in sys.path:
        sys.path.insert(0, ROOT)
    if not hasattr(bpy.types.Scene, "umbra"):
        import addon
        addon.register()
