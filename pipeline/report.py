"""The comparison's report.html: the images and the table, in one self-contained page."""
import html


def row_label(row):
    """A results.json method entry's name for people: the method, with the texture size
    of a bake (``cycles_bake`` runs at several)."""
    params = row.get("params", {})
    for key, unit in (("texels", ""), ("samples", " spp")):
        if key in params:
            return f"{row['method']} {params[key]}{unit}"
    mask = row.get("mask") or ""
    if mask.startswith(row["method"] + "_"):
        return f"{row['method']} {mask[len(row['method']) + 1:-4]}"
    return row["method"]


def write_report(path, results):
    """Write ``report.html`` for a results.json dictionary (images are referenced by name)."""
    ref = results["reference"]
    rows = []
    for m in results["methods"]:
        def num(key, fmt):
            return "" if m.get(key) is None else format(m[key], fmt)
        rows.append(
            "<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in (
                row_label(m), m["status"], num("iou", ".4f"), num("wrong_fraction", ".4%"),
                num("max_edge_distance_px", ".1f"), num("seconds_build", ".4f"), num("seconds_mask", ".4f"),
                m["reason"], ", ".join(f"{k}={v}" for k, v in m["params"].items()),
            )) + "</tr>")
    figures = [("reference.png", f"Cycles reference ({ref['samples']} spp, {ref['seconds']:.3f} s)")]
    for m in results["methods"]:
        if m.get("mask"):
            figures.append((m["mask"], row_label(m)))
            figures.append((f"diff_{m['mask']}", f"{row_label(m)}: red false shadow, blue false lit"))
    figs = "\n".join(
        f'<figure><img src="{html.escape(src)}" alt="{html.escape(cap)}"><figcaption>{html.escape(cap)}</figcaption></figure>'
        for src, cap in figures)
    w, h = results["resolution"]
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Umbra: {html.escape(results['scene'])}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #bbb; padding: 4px 8px; font-size: 90%; }}
figure {{ display: inline-block; margin: 0 1em 1em 0; }} img {{ image-rendering: pixelated; width: 256px; }}
</style></head><body>
<h1>Umbra comparison: {html.escape(results['scene'])}</h1>
<p>{w}x{h} pixels. Reference: {html.escape(ref['engine'])}, {ref['samples']} sample(s) per pixel, hard shadows at
pixel centres, {ref['seconds']:.3f} s for its two renders. Masks: white lit, black shadow, grey outside the domain
(pixels the light does not reach even without shadows).</p>
<table><tr><th>method</th><th>status</th><th>IoU</th><th>wrong</th><th>worst edge distance (px)</th>
<th>build s</th><th>mask s</th><th>reason</th><th>params</th></tr>
{''.join(rows)}
</table>
<h2>Images</h2>
{figs}
<h2>Speed against accuracy</h2>
<img src="chart.png" alt="seconds against error" style="width:600px">
</body></html>
"""
    with open(path, "w", encoding="utf-8") as f:
        f.write(page)
