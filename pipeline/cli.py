"""``python -m pipeline ...`` and ``blender --background --python pipeline/run.py -- ...``."""
import argparse
import os
import sys

from . import cli_args as A


_BENCH_METHODS = "ground_plane,shadow_volume,shadow_map"


def _parser():
    p = A.Parser(prog="python -m pipeline", description="Umbra's headless pipeline.")
    sub = p.add_subparsers(dest="command", required=True)

    c = sub.add_parser("compare", help="compare shadow methods against a Cycles reference on one scene")
    c.add_argument("scene", type=A.scene_arg, help="a .blend path or a built-in scene name")
    c.add_argument("--out", required=True, type=A.out_dir, help="folder for results.json, images, chart and report")
    c.add_argument("--methods", type=A.name_list(A.methods_known, "method(s)"),
                   help="comma-separated method names (default: all)")
    c.add_argument("--resolution", nargs=2, type=A.pixels, metavar=("W", "H"), help="override the render size")
    c.add_argument("--samples", type=A.bounded_int(1, 65536, "samples"), default=1,
                   help="Cycles samples per pixel for the reference")
    c.add_argument("--cameras", type=A.bounded_int(1, 64, "cameras"), default=1,
                   help="views to measure from: every camera in the .blend, or the scene camera "
                        "orbited round the scene (one build per method, a mask per view)")
    c.add_argument("--bake-sizes", default="256,1024,4096", type=A.int_list(A.MIN_BAKE, A.MAX_BAKE, "bake sizes"),
                   help="texture sizes of the cycles_bake method (comma-separated)")

    s = sub.add_parser("scenes", help="(re)build the built-in scenes in blend_scenes/<release>/")
    s.add_argument("--if-missing", action="store_true",
                   help="only build scenes not yet built from the current code for this release")
    s.add_argument("names", nargs="*", type=A.builtin_scene, help="scene names (default: all)")

    b = sub.add_parser("bench", help="time the methods against Cycles on growing meshes")
    b.add_argument("--triangles", type=A.int_list(8, 10**8, "triangle counts"),
                   help="comma-separated caster sizes (default 10000,100000,1000000; 5000,20000 with --database)")
    b.add_argument("--resolution", nargs=2, type=A.pixels, default=(512, 512), metavar=("W", "H"))
    b.add_argument("--methods", default=_BENCH_METHODS, type=A.name_list(A.methods_known, "method(s)"),
                   help="comma-separated method names (with --scans: shadow_volume,scanline,shadow_map,auto)")
    b.add_argument("--out", type=A.out_dir, help="also write the table as JSON here")
    b.add_argument("--scans", nargs="?", const="all",
                   help="time the methods on the scanned-style scenes (pipeline.scan_meshes; comma-separated "
                        "names, default all) at --sizes, against one Cycles 1-spp render")
    b.add_argument("--sizes", default="256,512", type=A.int_list(8, 4096, "render sizes"),
                   help="square render sizes for --scans")
    b.add_argument("--repeats", type=A.bounded_int(1, 20, "repeats"), default=2,
                   help="with --scans: runs of each method, a Cycles render between, the fastest of each side kept")
    b.add_argument("--cold", action="store_true",
                   help="with --scans: no untimed warm-up first, so the first row carries the process's start-up "
                        "(Cycles' device and kernels, numba's import) on both sides")
    b.add_argument("--receivers", type=A.int_list(8, 10**7, "receiver counts"), help="comma-separated receiver counts: time the polygon database's "
                                       "build and views instead (e.g. 1000,10000,50000)")
    b.add_argument("--views", type=A.bounded_int(1, 64, "views"), default=3, help="cameras per scene for --receivers")
    b.add_argument("--texture", action="store_true",
                   help="time texture bakes against Blender's uv.sphere_project instead")
    b.add_argument("--database", action="store_true",
                   help="time the polygon database instead: a sphere over a plane at --triangles (default "
                        "5000,20000), --objects small objects and the scanned models, each against one Cycles render")
    b.add_argument("--objects", default="2000", type=A.int_list(1, 10**6, "object counts"),
                   help="object counts for --database")
    b.add_argument("--penumbra", type=A.int_list(2, 256, "light samples"),
                   help="comma-separated light samples: time Umbra and Penumbra instead (e.g. 16,64,256)")
    b.add_argument("--corners", default="10000,100000,1000000", type=A.int_list(8, 10**8, "corner counts"), help="mesh sizes for --texture")
    b.add_argument("--scale", action="store_true", help="the production-scale grid instead (pipeline/bench_scale.py; "
                   "--out is then a folder)")
    b.add_argument("--quick", action="store_true", help="with --scale: one row of each shape")
    b.add_argument("--budget", type=A.positive_float, default=120.0, help="with --scale: seconds a row may run")
    b.add_argument("--scale-rows", help="with --scale: the grid's rows to run, ';'-separated labels")
    b.add_argument("--reruns", type=A.bounded_int(0, 100, "re-runs"), default=0,
                   help="with --scale: run each method this many times in all (one Cycles render after each of "
                        "the first 2, as without it) and print the second and last run against the first")
    b.add_argument("--scale-methods", default="ground_plane,shadow_volume,shadow_map,scanline,polygon_db",
                   type=A.name_list(A.methods_known, "method(s)"),
                   help="with --scale: comma-separated method names")

    w = sub.add_parser("sweep", help="a method's parameter grid against Cycles on one scene")
    w.add_argument("method", choices=["shadow_map"])
    w.add_argument("--scene", required=True, type=A.scene_arg, help="a .blend path or a built-in scene name")
    w.add_argument("--out", required=True, type=A.out_dir, help="folder for sweep.json, sweep.md and the charts")
    w.add_argument("--resolution", nargs=2, type=A.pixels, metavar=("W", "H"), help="override the render size")
    w.add_argument("--map-resolutions", default="256,512,1024,2048,4096",
                   type=A.int_list(A.MIN_MAP, A.MAX_MAP, "map resolutions"), help="comma-separated map sizes")

    t = sub.add_parser("texture", help="baked texture mappings against the exact ones, per pixel")
    t.add_argument("scene", type=A.scene_arg, help="a .blend path or a built-in scene name (textured)")
    t.add_argument("--out", required=True, type=A.out_dir, help="folder for texture.json, texture.md and the charts")
    t.add_argument("--resolution", nargs=2, type=A.pixels, metavar=("W", "H"), help="render size (default 160 120)")

    a = sub.add_parser("atlas", help="every method on every built-in scene beside Blender's engines; "
                                     "'atlas merge FOLDER ...' joins shards")
    a.add_argument("action", nargs="?", choices=["run", "merge"], default="run")
    a.add_argument("folders", nargs="*", help="for merge: the shard output folders")
    a.add_argument("--out", required=True, type=A.out_dir, help="folder for atlas.json, atlas.html and the charts")
    a.add_argument("--scenes", type=A.name_list(A.scenes_known, "scene(s)"),
                   help="comma-separated built-in scene names (default: all)")
    a.add_argument("--jobs", type=A.bounded_int(1, 64, "jobs"), default=2, help="processes at once (one bpy each)")
    a.add_argument("--shard", type=A.shard, help="I/N: run the I-th of N shares of the work")
    a.add_argument("--resolution", nargs=2, type=A.pixels, metavar=("W", "H"), help="override the render size")
    a.add_argument("--bake-sizes", default="256,1024", type=A.int_list(A.MIN_BAKE, A.MAX_BAKE, "bake sizes"),
                   help="texture sizes of cycles_bake")
    a.add_argument("--quick", action="store_true", help="a miniature atlas: no EEVEE, fewer settings")

    st = sub.add_parser("stability", help="each method against Cycles as one condition moves toward where it breaks")
    st.add_argument("--out", required=True, type=A.out_dir,
                    help="folder for stability.json, stability.md and a chart per sweep")
    st.add_argument("--sweeps", type=A.name_list(A.sweeps_known, "sweep(s)"),
                    help="comma-separated sweep names (default: all)")
    st.add_argument("--resolution", nargs=2, type=A.pixels, default=(256, 256), metavar=("W", "H"))

    so = sub.add_parser("soft", help="soft shadows: each method's light-sampled mode against Cycles' soft shadows")
    so.add_argument("scene", type=A.scene_arg, help="a .blend path or a built-in scene name")
    so.add_argument("--out", required=True, type=A.out_dir,
                    help="folder for soft.json, soft.md, charts and visibility images")
    so.add_argument("--methods", default=",".join(("ground_plane", "shadow_volume", "shadow_map", "scanline")),
                    type=A.name_list(A.soft_methods_known, "method(s)"))
    so.add_argument("--light-samples", default="1,4,16,64", type=A.int_list(1, 4096, "light samples"),
                    help="comma-separated counts of light samples")
    so.add_argument("--light-size", type=A.positive_float,
                    help="the light's size (sun: angle in degrees; lamp: radius); default its own, "
                         "or 5 degrees / 0.2 when it has none")
    so.add_argument("--reference-samples", type=A.bounded_int(1, 65536, "reference samples"), default=256, help="Cycles samples of each of two renders")
    so.add_argument("--resolution", nargs=2, type=A.pixels, metavar=("W", "H"))

    u = sub.add_parser("atlas-unit", help=argparse.SUPPRESS)
    u.add_argument("unit")
    u.add_argument("--out", required=True)
    u.add_argument("--resolution", nargs=2, type=A.pixels)
    u.add_argument("--bake-sizes", default="256,1024", type=A.int_list(A.MIN_BAKE, A.MAX_BAKE, "bake sizes"))
    u.add_argument("--quick", action="store_true")

    x = sub.add_parser("export", help="build a scene's baked shadows, write scene.glb and viewer.html")
    x.add_argument("scene", help="a .blend path or a built-in scene name")
    x.add_argument("--out", required=True, help="folder for scene.glb and viewer.html")
    x.add_argument("--method", choices=["polygon_db", "ground_plane"], default="polygon_db",
                   help="polygon_db: every receiver's shadows (default); ground_plane: the ground's only")

    e = sub.add_parser("extension", help="build the installable extension zip")
    e.add_argument("--out", default="dist", type=A.out_dir, help="folder for umbra-<version>-<platform>.zip")
    e.add_argument("--platform", choices=["this", "all", "linux-x64", "windows-x64", "macos-arm64"], default="this",
                   help="the platform whose numba and llvmlite wheels the zip carries (one zip per platform)")
    return p


def main(argv=None):
    args = _parser().parse_args(argv)
    from addon.core.errors import UmbraError
    try:
        if args.command == "extension":
            from .extension import PLATFORMS, build_zip
            chosen = list(PLATFORMS) if args.platform == "all" else [None if args.platform == "this" else args.platform]
            for platform in chosen:
                print(build_zip(args.out, platform))
            return 0
        from .blender_env import ensure_addon
        ensure_addon()
        if args.command == "scenes":
            from .scenes import build
            for path in build(args.names or None, if_missing=args.if_missing):
                print(f"wrote {path}")
        elif args.command == "compare":
            from .compare import compare
            compare(args.scene, args.out, args.methods, args.resolution, args.samples, cameras=args.cameras,
                    bake_sizes=_listed(args.bake_sizes))
            print(f"report: {os.path.abspath(os.path.join(args.out, 'report.html'))}")
        elif args.command == "atlas":
            from .atlas import atlas, merge
            from .atlas_report import format_summary
            if args.action == "merge":
                doc = merge(args.folders or [args.out], args.out)
            else:
                doc = atlas(args.out, args.scenes, args.jobs, args.shard,
                            args.resolution, tuple(_listed(args.bake_sizes)), args.quick)
            if isinstance(doc, dict):
                print(format_summary(doc["summary"]))
        elif args.command == "stability":
            from .stability import format_breakdowns, stability
            result = stability(args.out, args.sweeps, tuple(args.resolution))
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
                light = scene_read.chosen_light(bpy.context.scene)
                if light is None:
                    raise UmbraError(f"The scene '{args.scene}' has no light to give a size.")
                if light.data.type == 'SUN':
                    size = math.radians(size)
            result = soft_compare(args.scene, args.out, _listed(args.methods),
                                  _listed(args.light_samples), size, args.reference_samples,
                                  args.resolution)
            print(soft_table(result))
        elif args.command == "export":
            from .export import export
            export(args.scene, args.out, args.method)
        elif args.command == "atlas-unit":
            from .atlas import run_unit
            run_unit(args.unit, args.out, args.resolution, tuple(_listed(args.bake_sizes)),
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
                                      tuple(_listed(args.map_resolutions)))
            print(format_table(result["rows"]))
            print(f"charts: {os.path.abspath(args.out)}")
        elif args.command == "bench":
            from .bench import bench, bench_polygon_db, bench_texture
            if args.scale:
                from .bench_scale import bench_scale
                bench_scale(args.quick, args.scale_rows.split(";") if args.scale_rows else None,
                            tuple(_listed(args.scale_methods)), budget_s=args.budget,
                            out=args.out or "out/bench_scale", reruns=args.reruns)
                return 0
            if args.receivers:
                bench_polygon_db(args.receivers, tuple(args.resolution),
                                 args.views, args.out)
                return 0
            if args.scans:
                from .bench import SCAN_METHODS, bench_scans
                given = _listed(args.methods)
                methods = SCAN_METHODS if given == _listed(_BENCH_METHODS) else tuple(given)
                bench_scans(None if args.scans == "all" else args.scans.split(","), _listed(args.sizes), methods,
                            args.out, warm=not args.cold, repeats=args.repeats)
                return 0
            if args.database:
                from .bench_database import bench_database
                bench_database(args.triangles or [5000, 20000], tuple(args.resolution), tuple(_listed(args.objects)))
                return 0
            if args.penumbra:
                from .soft import bench_penumbra
                bench_penumbra(args.penumbra)
                return 0
            if args.texture:
                bench_texture(_listed(args.corners), args.out)
                return 0
            bench(args.triangles or [10000, 100000, 1000000], tuple(args.resolution), args.out, tuple(_listed(args.methods)))
    except UmbraError as err:
        print(f"umbra: {err}", file=sys.stderr)
        return 2
    except RuntimeError as err:
        # What Blender raises (an operator's error, a file it cannot read), in its words.
        print(f"umbra: {str(err).removeprefix('Error: ').strip()}", file=sys.stderr)
        return 2
    except OSError as err:
        # A folder that became unwritable, a full disk: said plainly, as the rest.
        print(f"umbra: {err.strerror or err}{f': {err.filename}' if err.filename else ''}", file=sys.stderr)
        return 2
    return 0


def _listed(value):
    """A list argument: parsed by its type when given, the default string otherwise."""
    if isinstance(value, str):
        return [int(v) if v.strip().lstrip("-").isdigit() else v.strip() for v in value.split(",")]
    return list(value)
