"""All of Umbra's settings: one PropertyGroup behind ``Scene.umbra``."""
import math

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty,
                       PointerProperty)

from .operators import bake_uv


def _is_light(_self, obj):
    return obj.type == 'LIGHT'


def _is_mesh(_self, obj):
    return obj.type == 'MESH'


class UmbraSettings(bpy.types.PropertyGroup):
    light: PointerProperty(
        name="Light", type=bpy.types.Object, poll=_is_light,
        description="Light that casts the shadows (empty: the scene's first light)")
    ground: PointerProperty(
        name="Ground", type=bpy.types.Object, poll=_is_mesh,
        description="Flat mesh that receives ground-plane shadows "
                    "(empty: the lowest upward-facing flat mesh)")
    shadow_offset: FloatProperty(
        name="Offset", default=0.002, min=0.0, soft_max=0.1, subtype='DISTANCE', unit='LENGTH',
        description="How far shadow meshes float above the ground, so they do not z-fight with it")
    horizon_limit: FloatProperty(
        name="Horizon Limit", default=math.radians(2.0), min=math.radians(0.01),
        max=math.radians(45.0), subtype='ANGLE',
        description="Refuse lights closer than this to the ground's horizon, "
                    "whose shadows would stretch almost to infinity")
    clip_to_ground: BoolProperty(
        name="Clip to Ground", default=True,
        description="Cut shadows to the ground's outline (its convex hull) so they never hang in the air")
    shadow_color: FloatVectorProperty(
        name="Shadow Color", subtype='COLOR', size=4, min=0.0, max=1.0,
        default=(0.02, 0.02, 0.02, 1.0), description="Colour of the shadow material")
    tex_s_map: EnumProperty(name="S Mapping", items=bake_uv.S_ITEMS, default='SPHERE',
                            description="Texture to intermediate surface")
    tex_o_map: EnumProperty(name="O Mapping", items=bake_uv.O_ITEMS, default='NORMAL',
                            description="Intermediate surface to the object")
    volume_infinite: BoolProperty(
        name="To Infinity", default=False,
        description="Extrude shadow volumes to infinity in homogeneous coordinates "
                    "instead of to a distance that covers the scene")
    volume_count: EnumProperty(
        name="Count", default='AUTO',
        items=[('AUTO', "Auto", "z-pass where the volume lies in front of the camera, z-fail elsewhere"),
               ('ZPASS', "z-pass", "Count volume faces between the eye and the point (wrong with the eye inside a volume)"),
               ('ZFAIL', "z-fail", "Count volume faces behind the point (needs closed volumes)")],
        description="How the +1/-1 count of shadow-volume faces is taken")
    map_resolution: IntProperty(
        name="Resolution", default=0, min=0, max=65536, soft_max=8192,
        description="Shadow map size in texels (0: from what the camera sees, for the Auto target IoU); "
                    "each face of a point light's cube map gets half. A map over the memory budget "
                    "(about 32 bytes a texel, 4 GiB) is refused")
    map_bias: FloatProperty(
        name="Bias", default=1.0, min=0.0, soft_max=20.0,
        description="Constant depth bias, in texels of the map: too little gives shadow acne, "
                    "too much detaches shadows from their casters (peter panning)")
    map_slope_bias: FloatProperty(
        name="Slope Bias", default=2.0, min=0.0, soft_max=20.0,
        description="Extra bias in texels per unit of tan(angle to the light), for surfaces "
                    "the light grazes")
    map_kernel: IntProperty(
        name="PCF Kernel", default=1, min=1, max=9,
        description="Percentage-closer filtering over a k x k block of texels (1: none)")
    polygon_db_shade: FloatProperty(
        name="Shade", default=0.25, min=0.0, max=1.0, subtype='FACTOR',
        description="The shadowed fragments' material is the lit one with its colour multiplied by this")
    polygon_db_memory_gb: FloatProperty(
        name="Memory Budget (GB)", default=4.0, min=0.1, max=1024.0,
        description="Build Polygon Database refuses, before cutting, a scene it estimates would need more "
                    "memory than this")
    auto_target_iou: FloatProperty(
        name="Auto Target IoU", default=0.99, min=0.5, max=1.0,
        description="The accuracy Auto Mask aims for: a shadow map it picks is no larger than this asks")
    soft_shadows: BoolProperty(
        name="Soft Shadows", default=False,
        description="Sample the light's size (a sun's angle, a lamp's radius) and average the samples' masks "
                    "into a visibility in [0, 1]")
    soft_samples: IntProperty(
        name="Light Samples", default=16, min=1, max=256,
        description="Hard lights standing for the light's size, spread evenly over its disc")
    threads: IntProperty(
        name="Threads", default=0, min=0, max=1024,
        description="Most CPU threads Umbra's kernels use (0: all cores); the UMBRA_THREADS environment "
                    "variable overrides it. Results are the same for any number")
