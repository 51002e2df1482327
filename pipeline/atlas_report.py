"""The atlas's summary, charts and page."""
import html
import os

from .charts import figure
from .report import row_label

#: Rows that are Blender's own engines (anchors), not Umbra's methods.
ANCHOR_METHODS = ("cycles", "workbench", "eevee", "cycles_bake")
#: "Within IoU 0.99 of the reference", the atlas's accuracy bar.
IOU_BAR = 0.99


def _seconds(row):
    return row["seconds_build"] + row["seconds_mask"]


def pareto_front(points):
    """The points ``[(seconds, error, label)]`` no other point beats on both, by seconds."""
    front, best = [], float("inf")
    for p in sorted(points, key=lambda p: (p[0], p[1])):
        if p[1] < best:
            front.append(p)
            best = p[1]
    return front


def _dominated(front, seconds, error):
    """True when some point of ``front`` is at least as fast and at least as accurate."""
    return any(s <= seconds and e <= error for s, e, _ in front)


def summary_rows(results):
    """Per scene: our fastest method within IoU 0.99, Cycles at one sample, Workbench and
    EEVEE, and whether our Pareto front beats each engine's point."""
    rows = []
    for res in results:
        ok = [r for r in res["methods"] if r["status"] == "ok"]
        ours = [r for r in ok if r["method"] not in ANCHOR_METHODS]
        front = pareto_front([(_seconds(r), 1 - r["iou"], row_label(r)) for r in ours])
        good = sorted((r for r in ours if r["iou"] >= IOU_BAR), key=_seconds)
        row = {"scene": res["scene"], "best": None, "front": [label for _, _, label in front]}
        if good:
            row["best"] = {"method": row_label(good[0]), "seconds": round(_seconds(good[0]), 4),
                           "iou": round(good[0]["iou"], 4)}
        for name, pick in (("cycles_1spp", lambda r: r["method"] == "cycles" and r["params"].get("samples") == 1),
                           ("workbench", lambda r: r["method"] == "workbench"),
                           ("eevee", lambda r: r["method"] == "eevee")):
            anchor = next((r for r in ok if pick(r)), None)
            if anchor is None:
                row[name] = None
                continue
            row[name] = {"seconds": round(_seconds(anchor), 4), "iou": round(anchor["iou"], 4),
                         "beaten_by_front": _dominated(front, _seconds(anchor), 1 - anchor["iou"])}
        # AUTO runs the method it picks, plus the choice: on the front when nothing of
        # ours is as accurate and more than 10% faster.
        auto = next((r for r in ours if r["method"] == "auto"), None)
        row["auto"] = None if auto is None else {
            "chosen": auto["params"].get("chosen"), "seconds": round(_seconds(auto), 4), "iou": round(auto["iou"], 4),
            "on_front": not any(_seconds(r) < 0.9 * _seconds(auto) and 1 - r["iou"] <= 1 - auto["iou"]
                                for r in ours if r is not auto)}
        c1 = row["cycles_1spp"]
        row["faster_than_cycles_1spp_within_bar"] = bool(good and c1 and _seconds(good[0]) < c1["seconds"])
        rows.append(row)
    return rows


def format_summary(rows):
    """The summary as a text table."""
    def cell(entry):
        if not entry:
            return "-"
        mark = " (beaten)" if entry.get("beaten_by_front") else ""
        return f"{entry['seconds']:.3f} s / {entry['iou']:.4f}{mark}"
    head = f"{'scene':<17}{'ours: fastest within IoU 0.99':<38}{'Cycles 1 spp':<30}{'Workbench':<30}{'EEVEE':<30}" \
           f"{'AUTO':<40}"
    lines = [head, "-" * len(head)]
    for r in rows:
        best = f"{r['best']['method']}: {r['best']['seconds']:.3f} s / {r['best']['iou']:.4f}" if r["best"] else "-"
        auto = r.get("auto")
        auto_text = (f"{auto['chosen']}: {auto['seconds']:.3f} s / {auto['iou']:.4f}"
                     f"{' (on the front)' if auto['on_front'] else ''}") if auto else "-"
        lines.append(f"{r['scene']:<17}{best:<38}{cell(r['cycles_1spp']):<30}{cell(r['workbench']):<30}"
                     f"{cell(r['eevee']):<30}{auto_text:<40}")
    return "\n".join(lines)


def _scene_chart(path, res):
    ok = [r for r in res["methods"] if r["status"] == "ok"]
    with figure(path, (7, 4.5)) as (fig, ax):
        colours = {}
        for r in ok:
            colour = colours.setdefault(r["method"], f"C{len(colours) % 10}")
            anchor = r["method"] in ANCHOR_METHODS
            ax.scatter([_seconds(r)], [max(1 - r["iou"], 1e-5)], color=colour, s=90 if anchor else 40,
                       marker="*" if anchor else "o", edgecolors="black" if anchor else "none",
                       label=r["method"] if r["method"] not in ax.get_legend_handles_labels()[1] else None)
            if r["method"] in ("cycles", "cycles_bake", "shadow_map"):
                ax.annotate(row_label(r).split(" ", 1)[-1], (_seconds(r), max(1 - r["iou"], 1e-5)), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")
        front = pareto_front([(_seconds(r), max(1 - r["iou"], 1e-5), row_label(r))
                              for r in ok if r["method"] not in ANCHOR_METHODS])
        if front:
            ax.step([p[0] for p in front], [p[1] for p in front], where="post", color="black", lw=1,
                    label="Umbra's Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("seconds (log; engines: one render)")
        ax.set_ylabel("error = 1 - IoU against the reference (log; 0 drawn at 1e-5)")
        ax.set_title(f"{res['scene']}: speed against accuracy (stars: Blender's engines)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")


def _growth_chart(path, growth, axis, xlabel):
    with figure(path, (6.5, 4.5)) as (fig, ax):
        methods = sorted({r["method"] for r in growth[axis]})
        for k, method in enumerate(methods):
            pts = sorted((r["x"], r["seconds"]) for r in growth[axis] if r["method"] == method)
            slope = growth.get("slopes", {}).get(axis, {}).get(method)
            label = f"{method} (slope {slope:.2f})" if slope is not None else method
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", color=f"C{k}", label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("seconds (build + mask; Cycles: one render)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)


def write_charts(out, atlas_doc):
    """pareto_<scene>.png for each scene, growth_triangles.png and growth_resolution.png."""
    for res in atlas_doc["scenes"]:
        _scene_chart(os.path.join(out, f"pareto_{res['scene']}.png"), res)
    growth = atlas_doc.get("growth")
    if growth:
        _growth_chart(os.path.join(out, "growth_triangles.png"), growth, "triangles", "triangles (log)")
        _growth_chart(os.path.join(out, "growth_resolution.png"), growth, "resolution",
                      "image width = height in pixels (log)")


def write_atlas_html(path, atlas_doc):
    """atlas.html: the summary, then per scene the reference, every mask and difference
    image, the table and the chart; then the growth charts."""
    esc = html.escape
    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>Umbra atlas</title><style>"
             "body{font-family:sans-serif;margin:2em} table{border-collapse:collapse} td,th{border:1px solid #bbb;"
             "padding:3px 6px;font-size:85%} figure{display:inline-block;margin:0 .6em .6em 0} "
             "figure img{width:160px;image-rendering:pixelated} figcaption{font-size:75%}</style></head><body>",
             "<h1>Umbra: the speed-accuracy atlas</h1><h2>Summary</h2>",
             f"<pre>{esc(format_summary(atlas_doc['summary']))}</pre>"]
    for res in atlas_doc["scenes"]:
        scene = res["scene"]
        parts.append(f"<h2>{esc(scene)}</h2><p>{res['resolution'][0]}x{res['resolution'][1]}; reference "
                     f"Cycles {res['reference']['samples']} spp point-sampled, {res['reference']['seconds']:.3f} s"
                     "</p>")
        parts.append(f"<img src='pareto_{esc(scene)}.png' style='width:640px'><br>")
        figs = [("reference.png", "reference")]
        for r in res["methods"]:
            if r.get("mask"):
                figs += [(r["mask"], row_label(r)), (f"diff_{r['mask']}", f"{row_label(r)}: difference")]
        parts.append("".join(f"<figure><img src='{esc(scene)}/{esc(src)}'><figcaption>{esc(cap)}</figcaption>"
                             "</figure>" for src, cap in figs))
        parts.append("<table><tr><th>method</th><th>status</th><th>IoU</th><th>build s</th><th>mask s</th>"
                     "<th>reason / why</th></tr>")
        for r in res["methods"]:
            iou = "" if r.get("iou") is None else f"{r['iou']:.4f}"
            why = r["reason"] or r["params"].get("why", "")
            parts.append(f"<tr><td>{esc(row_label(r))}</td><td>{esc(r['status'])}</td><td>{iou}</td>"
                         f"<td>{r['seconds_build']:.4f}</td><td>{r['seconds_mask']:.4f}</td><td>{esc(why)}</td></tr>")
        parts.append("</table>")
    if atlas_doc.get("growth"):
        parts.append("<h2>Cost growth</h2><img src='growth_triangles.png'><img src='growth_resolution.png'>")
    parts.append("</body></html>")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(parts))
