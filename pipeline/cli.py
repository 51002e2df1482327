"""``python -m pipeline ...`` and ``blender --background --python pipeline/run.py -- ...``."""
import argparse
import os
import sys


def _parser():
    p = argparse.ArgumentParser(prog="python -m pipeline", description="Umbra's headless pipeline.")
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("compare", help="compare shadow methods against a Cycles reference on one scene")
    c.add_argument("scene", help="a .blend path or a built-in scene name")
    c.add_argument("--out", required=True, help="folder for results.json, images, chart and report")
    c.add_argument("--methods", help="comma-separated method names (default: all)")
    c.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"), help="override the render size")
    c.add_argument("--samples", type=int, default=1, help="Cycles samples per pixel for the reference")
    c.add_argument("--cameras", type=int, default=1,
                   help="views to measure from: every camera in the .blend, or the scene camera "
                        "orbited round the scene (one build per method, a mask per view)")
    c.add_argument("--bake-sizes", default="256,1024,4096",
                   help="texture sizes of the cycles_bake method (comma-separated)")

    s = sub.add_parser("scenes", help="(re)build the built-in scenes in blend_scenes/<release>/")
    s.add_argument("--if-missing", action="store_true",
                   help="only build scenes not yet built from the current code for this release")
    s.add_argument("names", nargs="*", help="scene names (default: all)")

    b = sub.add_parser("bench", help="time the methods against Cycles on growing meshes")
    b.add_argument("--triangles", default="10000,100000,1000000", help="comma-separated caster sizes")
    b.add_argument("--resolution", nargs=2, type=int, default=(512, 512), metavar=("W", "H"))
    b.add_argument("--methods", default="ground_plane,shadow_volume,shadow_map",
                   help="comma-separated method names")
    b.add_argument("--out", help="also write the table as JSON here")
    b.add_argument("--receivers", help="comma-separated receiver counts: time the polygon database's "
                                       "build and views instead (e.g. 1000,10000,50000)")
    b.add_argument("--views", type=int, default=3, help="cameras per scene for --receivers")
    b.add_argument("--texture", action="store_true",
                   help="time texture bakes against Blender's uv.sphere_project instead")
    b.add_argument("--corners", default="10000,100000,1000000", help="mesh sizes for --texture")

    w = sub.add_parser("sweep", help="a method's parameter grid against Cycles on one scene")
    w.add_argument("method", choices=["shadow_map"])
    w.add_argument("--scene", required=True, help="a .blend path or a built-in scene name")
    w.add_argument("--out", required=True, help="folder for sweep.json, sweep.md and the charts")
    w.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"), help="override the render size")
    w.add_argument("--map-resolutions", default="256,512,1024,2048,4096", help="comma-separated map sizes")

    t = sub.add_parser("texture", help="baked texture mappings against the exact ones, per pixel")
    t.add_argument("scene", help="a .blend path or a built-in scene name (textured)")
    t.add_argument("--out", required=True, help="folder for texture.json, texture.md and the charts")
    t.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"), help="render size (default 160 120)")

    a = sub.add_parser("atlas", help="every method on every built-in scene beside Blender's engines; "
                                     "'atlas merge FOLDER ...' joins shards")
    a.add_argument("action", nargs="?", choices=["run", "merge"], default="run")
    a.add_argument("folders", nargs="*", help="for merge: the shard output folders")
    a.add_argument("--out", required=True, help="folder for atlas.json, atlas.html and the charts")
    a.add_argument("--scenes", help="comma-separated built-in scene names (default: all)")
    a.add_argument("--jobs", type=int, default=2, help="processes at once (one bpy each)")
    a.add_argument("--shard", help="I/N: run the I-th of N shares of the work")
    a.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"), help="override the render size")
    a.add_argument("--bake-sizes", default="256,1024", help="texture sizes of cycles_bake")
    a.add_argument("--quick", action="store_true", help="a miniature atlas: no EEVEE, fewer settings")

    st = sub.add_parser("stability", help="each method against Cycles as one condition moves toward where it breaks")
    st.add_argument("--out", required=True, help="folder for stability.json, stability.md and a chart per sweep")
    st.add_argument("--sweeps", help="comma-separated sweep names (default: all)")
    st.add_argument("--resolution", nargs=2, type=int, default=(256, 256), metavar=("W", "H"))

    so = sub.add_parser("soft", help="soft shadows: each method's light-sampled mode against Cycles' soft shadows")
    so.add_argument("scene", help="a .blend path or a built-in scene name")
    so.add_argument("--out", required=True, help="folder for soft.json, soft.md, charts and visibility images")
    so.add_argument("--methods", default=",".join(("ground_plane", "shadow_volume", "shadow_map", "scanline")))
    so.add_argument("--light-samples", default="1,4,16,64", help="comma-separated counts of light samples")
    so.add_argument("--light-size", type=float,
                    help="the light's size (sun: angle in degrees; lamp: radius); default its own, "
                         "or 5 degrees / 0.2 when it has none")
    so.add_argument("--reference-samples", type=int, default=256, help="Cycles samples of each of two renders")
    so.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"))

    u = sub.add_parser("atlas-unit", help=argparse.SUPPRESS)
    u.add_argument("unit")
    u.add_argument("--out", required=True)
    u.add_argument("--resolution", nargs=2, type=int)
    u.add_argument("--bake-sizes", default="256,1024")
    u.add_argument("--quick", action="store_true")

    e = sub.add_parser("extension", help="build the installable extension zip")
    e.add_argument("--out", default="dist", help="folder for umbra-<version>.zip")
    return p


def main(argv=None):
    args = _parser().parse_args(argv)
    from addon.core.errors import UmbraError
    try:
        if args.command == "extension":
            from .extension import build_zip
            print(build_zip(args.out))
            return 0
        from .blender_env import ensure_addon
        ensure_addon()
        if args.command == "scenes":
            from .scenes import build
            for path in build(args.names or None, if_missing=args.if_missing):
                print(f"wrote {path}")
        elif args.command == "compare":
            from .compare import compare
            methods = args.methods.split(",") if args.methods else None
            compare(args.scene, args.out, methods, args.resolution, args.samples, cameras=args.cameras,
                    bake_sizes=[int(t) for t in args.bake_sizes.split(",")])
            print(f"report: {os.path.abspath(os.path.join(args.out, 'report.html'))}")
        elif args.command == "atlas":
            from .atlas import atlas, merge
            from .atlas_report import format_summary
            if args.action == "merge":
                doc = merge(args.folders or [args.out], args.out)
            else:
                shard = tuple(int(x) for x in args.shard.split("/")) if args.shard else None
                doc = atlas(args.out, args.scenes.split(",") if args.scenes else None, args.jobs, shard,
                            args.resolution, tuple(int(b) for b in args.bake_sizes.split(",")), args.quick)
            if isinstance(doc, dict):
                print(format_summary(doc["summary"]))
        elif args.command == "stability":
            from .stability import format_breakdowns, stability
            result = stability(args.out, args.sweeps.split(",") if args.sweeps else None, tuple(args.resolution))
            print(format_breakdowns(result["breakdowns"]))
        elif args.command == "soft":
            import math
            from .soft import format_table as soft_table, soft_compare
            size = args.light_size
            if size is not None:
                import bpy
                from . import scenes as scene_names
                scene_names.load(args.scene)
                from addon import scene_read
                if scene_read.chosen_light(bpy.context.scene).data.type == 'SUN':
                    size = math.radians(size)
            result = soft_compare(args.scene, args.out, args.methods.split(","),
                                  [int(n) for n in args.light_samples.split(",")], size, args.reference_samples,
                                  args.resolution)
            print(soft_table(result))
        elif args.command == "atlas-unit":
            from .atlas import run_unit
            run_unit(args.unit, args.out, args.resolution, tuple(int(b) for b in args.bake_sizes.split(",")),
                     args.quick, log=lambda line: print(line, flush=True))
        elif args.command == "texture":
            from .texture import format_table as texture_table, texture_report
            result = texture_report(args.scene, args.out, args.resolution)
            from .texture import format_blender
            print(texture_table(result["pairs"]))
            print(format_blender(result["blender"]))
            print(f"report: {os.path.abspath(args.out)}")
        elif args.command == "sweep":
            from .sweep import format_table, sweep_shadow_map
            result = sweep_shadow_map(args.scene, args.out, args.resolution,
                                      tuple(int(r) for r in args.map_resolutions.split(",")))
            print(format_table(result["rows"]))
            print(f"charts: {os.path.abspath(args.out)}")
        elif args.command == "bench":
            from .bench import bench, bench_polygon_db, bench_texture
            if args.receivers:
                bench_polygon_db([int(float(r)) for r in args.receivers.split(",")], tuple(args.resolution),
                                 args.views, args.out)
                return 0
            if args.texture:
                bench_texture([int(float(c)) for c in args.corners.split(",")], args.out)
                return 0
            bench([int(float(t)) for t in args.triangles.split(",")], tuple(args.resolution), args.out,
                  tuple(args.methods.split(",")))
    except UmbraError as err:
        print(f"umbra: {err}", file=sys.stderr)
        return 2
    return 0
