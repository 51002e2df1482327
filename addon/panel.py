"""The Umbra tab of the 3D View sidebar."""
import bpy


class _UmbraPanel:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Umbra"

    def draw_settings(self, context, names):
        col = self.layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        for name in names:
            col.prop(context.scene.umbra, name)


class UMBRA_PT_main(_UmbraPanel, bpy.types.Panel):
    bl_label = "Umbra"

    def draw(self, context):
        self.draw_settings(context, ("light", "ground"))


class UMBRA_PT_ground_shadow(_UmbraPanel, bpy.types.Panel):
    bl_label = "Ground-Plane Shadows"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        self.draw_settings(context, ("shadow_offset", "horizon_limit", "clip_to_ground", "shadow_color"))
        self.layout.operator("umbra.ground_shadow", icon='LIGHT_SUN')


class UMBRA_PT_shadow_volume(_UmbraPanel, bpy.types.Panel):
    bl_label = "Shadow Volumes"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        self.draw_settings(context, ("volume_infinite", "volume_count"))
        self.layout.operator("umbra.shadow_volume", icon='MOD_SOLIDIFY')


class UMBRA_PT_shadow_map(_UmbraPanel, bpy.types.Panel):
    bl_label = "Shadow Maps"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        self.draw_settings(context, ("map_resolution", "map_bias", "map_slope_bias", "map_kernel"))
        self.layout.operator("umbra.shadow_map", icon='IMAGE_ZDEPTH')


class UMBRA_PT_polygon_db(_UmbraPanel, bpy.types.Panel):
    bl_label = "Shadow Polygon Database"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        self.draw_settings(context, ("polygon_db_shade", "polygon_db_memory_gb"))
        self.layout.operator("umbra.polygon_db", icon='MOD_EDGESPLIT')
        self.layout.label(text="Hides the receivers; builds \"Umbra Polygon DB\"")


class UMBRA_PT_mask(_UmbraPanel, bpy.types.Panel):
    bl_label = "Mask"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        row = self.layout.row(align=True)
        row.operator("umbra.render_mask", text="Ground Plane Mask").method = 'GROUND_PLANE'
        row.operator("umbra.render_mask", text="Volume Mask").method = 'SHADOW_VOLUME'
        row.operator("umbra.render_mask", text="Map Mask").method = 'SHADOW_MAP'
        row = self.layout.row(align=True)
        row.operator("umbra.render_mask", text="Scan-Line Mask").method = 'SCANLINE'
        row.operator("umbra.render_mask", text="Database Mask").method = 'POLYGON_DB'
        self.draw_settings(context, ("auto_target_iou",))
        row = self.layout.row(align=True)
        row.operator("umbra.render_mask", text="Auto Mask", icon='AUTO').method = 'AUTO'
        row.operator("umbra.scanline_render", text="Scan-Line Render", icon='RENDER_STILL')
        self.layout.label(text="Writes the image \"Umbra Mask\" (1 lit, 0 shadow)")


class UMBRA_PT_soft(_UmbraPanel, bpy.types.Panel):
    bl_label = "Soft Shadows"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        self.draw_settings(context, ("soft_shadows", "soft_samples"))
        self.layout.operator("umbra.ground_penumbra", icon='LIGHT_AREA')
        self.layout.label(text="Masks average the samples when Soft Shadows is on")


class UMBRA_PT_texture(_UmbraPanel, bpy.types.Panel):
    bl_label = "Two-Part Texture Mapping"
    bl_parent_id = "UMBRA_PT_main"

    def draw(self, context):
        from .operators.bake_uv import O_ITEMS, S_ITEMS
        settings = context.scene.umbra
        self.draw_settings(context, ("tex_s_map", "tex_o_map"))
        col = self.layout.column(align=True)
        col.scale_y = 0.8
        col.label(text="S: " + dict((k, d) for k, _, d in S_ITEMS)[settings.tex_s_map])
        col.label(text="O: " + dict((k, d) for k, _, d in O_ITEMS)[settings.tex_o_map])
        row = self.layout.row(align=True)
        op = row.operator("umbra.bake_uv", icon='UV')
        op.s_map, op.o_map = settings.tex_s_map, settings.tex_o_map
        row.operator("umbra.texture_material", icon='TEXTURE')
