"""The add-on's classes and the one Scene pointer that holds its settings."""
import bpy

from .operators.export_gltf import UMBRA_OT_export_gltf, menu_entry
from .operators.bake_uv import UMBRA_OT_bake_uv, UMBRA_OT_texture_material
from .operators.ground_penumbra import UMBRA_OT_ground_penumbra
from .operators.ground_shadow import UMBRA_OT_ground_shadow
from .operators.polygon_db import UMBRA_OT_polygon_db
from .operators.render_mask import UMBRA_OT_render_mask
from .operators.scanline_render import UMBRA_OT_scanline_render
from .operators.shadow_map import UMBRA_OT_shadow_map
from .operators.shadow_volume import UMBRA_OT_shadow_volume
from .panel import (UMBRA_PT_ground_shadow, UMBRA_PT_main, UMBRA_PT_mask, UMBRA_PT_polygon_db, UMBRA_PT_shadow_map,
                    UMBRA_PT_shadow_volume, UMBRA_PT_soft, UMBRA_PT_texture)
from .properties import UmbraSettings

_classes = (
    UmbraSettings,
    UMBRA_OT_ground_shadow,
    UMBRA_OT_ground_penumbra,
    UMBRA_OT_shadow_volume,
    UMBRA_OT_shadow_map,
    UMBRA_OT_render_mask,
    UMBRA_OT_scanline_render,
    UMBRA_OT_polygon_db,
    UMBRA_OT_bake_uv,
    UMBRA_OT_texture_material,
    UMBRA_OT_export_gltf,
    UMBRA_PT_main,
    UMBRA_PT_ground_shadow,
    UMBRA_PT_shadow_volume,
    UMBRA_PT_shadow_map,
    UMBRA_PT_polygon_db,
    UMBRA_PT_mask,
    UMBRA_PT_soft,
    UMBRA_PT_texture,
)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(_classes)


#: Whether Umbra is registered: at a bpy-module process's exit compat.unregister_at_exit
#: unregisters it (and drops this module's bpy), and Blender's own shutdown then disables
#: the add-on again, which must be a no-op.
_registered = False


def register():
    global _registered
    _register_classes()
    bpy.types.Scene.umbra = bpy.props.PointerProperty(type=UmbraSettings)
    bpy.types.TOPBAR_MT_file_export.append(menu_entry)
    from . import compat
    compat.unregister_at_exit(unregister)
    _registered = True


def unregister():
    global _registered
    if not _registered:
        return
    _registered = False
    bpy.types.TOPBAR_MT_file_export.remove(menu_entry)
    del bpy.types.Scene.umbra
    _unregister_classes()
