"""Cost growth for the atlas: each method's seconds against the triangle count (a UV
sphere over a plane, 10^3 to 10^6 triangles) and against the image size (128 to 2048
pixels across, at 10^4 triangles), with Cycles at one sample in the same runs."""
import json
import os

import numpy as np

from .bench import bench_scene
from .methods import METHODS

TRIANGLES = (1_000, 10_000, 100_000, 1_000_000)
RESOLUTIONS = (128, 256, 512, 1024, 2048)
METHODS_GROWN = ("ground_plane", "shadow_volume", "shadow_map", "scanline", "polygon_db", "cycles")
#: Sizes past which a method is left out of the growth runs, for taking minutes there.
LIMITS = {"polygon_db": 100_000, "scanline": 100_000}


def _seconds(method, context, size):
    """Total seconds of one run of ``method`` (Cycles: its one-sample render), or None."""
    made = METHODS[method](context, size)
    run = made[0] if isinstance(made, list) else made
    return run.seconds_build + run.seconds_mask if run.status == "ok" else None


def fitted_slope(x, y):
    """Slope of log(y) against log(x) by least squares, None for fewer than two points."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    good = (x > 0) & (y > 0)
    if good.sum() < 2:
        return None
    return float(np.polyfit(np.log(x[good]), np.log(y[good]), 1)[0])


def growth(out_dir, triangles=TRIANGLES, resolutions=RESOLUTIONS, methods=METHODS_GROWN, base_size=256,
           base_triangles=10_000, log=print):
    """Run the growth series and write ``growth.json``: ``{"triangles": [...],
    "resolution": [...]}``, rows of ``method``, ``x``, ``seconds``."""
    import bpy

    from . import engines
    os.makedirs(out_dir, exist_ok=True)
    result = {"triangles": [], "resolution": []}

    def run_all(axis, x, size, n_triangles):
        for method in methods:
            if n_triangles > LIMITS.get(method, float("inf")):
                continue
            if method == "cycles":
                run = engines.cycles(bpy.context, size, samples=(1,))[0]
                seconds = run.seconds_mask if run.status == "ok" else None
            else:
                seconds = _seconds(method, bpy.context, size)
            if seconds is not None:
                result[axis].append({"method": method, "x": int(x), "seconds": round(seconds, 5)})
                log(f"growth: {axis} {x}: {method} {seconds:.3f} s")

    for n in triangles:
        bench_scene(n, (base_size, base_size))
        run_all("triangles", n, (base_size, base_size), n)
    for r in resolutions:
        bench_scene(base_triangles, (r, r))
        run_all("resolution", r, (r, r), base_triangles)
    for axis in ("triangles", "resolution"):
        for method in methods:
            rows = [row for row in result[axis] if row["method"] == method]
            slope = fitted_slope([r["x"] for r in rows], [r["seconds"] for r in rows])
            result.setdefault("slopes", {}).setdefault(axis, {})[method] = None if slope is None else round(slope, 3)
    with open(os.path.join(out_dir, "growth.json"), "w", encoding="utf-8") as f:
        json.dump(result, f, indent=2)
    return result
