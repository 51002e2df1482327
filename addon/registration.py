"""The add-on's classes and the one Scene pointer that holds its settings."""
import bpy

from .operators.ground_shadow import UMBRA_OT_ground_shadow
from .panel import UMBRA_PT_ground_shadow, UMBRA_PT_main
from .properties import UmbraSettings

_classes = (
    UmbraSettings,
    UMBRA_OT_ground_shadow,
    UMBRA_PT_main,
    UMBRA_PT_ground_shadow,
)
_register_classes, _unregister_classes = bpy.utils.register_classes_factory(_classes)


def register():
    _register_classes()
    bpy.types.Scene.umbra = bpy.props.PointerProperty(type=UmbraSettings)


def unregister():
    del bpy.types.Scene.umbra
    _unregister_classes()
