"""The Umbra tab of the 3D View sidebar."""
import bpy


class _UmbraPanel:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Umbra"


class UMBRA_PT_main(_UmbraPanel, bpy.types.Panel):
    bl_label = "Umbra"

    def draw(self, context):
        settings = context.scene.umbra
        col = self.layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        col.prop(settings, "light")
        col.prop(settings, "ground")


class UMBRA_PT_ground_shadow(_UmbraPanel, bpy.types.Panel):
    bl_label = "Ground-Plane Shadows"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        settings = context.scene.umbra
        col = self.layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        col.prop(settings, "shadow_offset")
        col.prop(settings, "horizon_limit")
        col.prop(settings, "clip_to_ground")
        col.prop(settings, "shadow_color")
        self.layout.operator("umbra.ground_shadow", icon='LIGHT_SUN')
