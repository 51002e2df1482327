"""Charts of the comparison: seconds against error."""
import os

# Headless: no display, so matplotlib must draw to files only.
os.environ.setdefault("MPLBACKEND", "Agg")


def speed_accuracy_chart(path, rows, reference_seconds, title):
    """Seconds (log) against error (1 - IoU), one point per method run, Cycles marked.

    ``rows`` are results.json method entries; only those with status ok are drawn.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    for row in rows:
        if row["status"] != "ok":
            continue
        seconds = row["seconds_build"] + row["seconds_mask"]
        from .report import row_label
        ax.scatter([seconds], [1.0 - row["iou"]], s=40, label=f"{row_label(row)} ({seconds:.3g} s)")
    ax.scatter([reference_seconds], [0.0], marker="*", s=160, color="black",
               label=f"Cycles reference ({reference_seconds:.3g} s)")
    ax.set_xscale("log")
    # Plain seconds on the log axis; the default minor labels collide.
    from matplotlib.ticker import LogLocator, StrMethodFormatter
    ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
    ax.xaxis.set_minor_formatter(StrMethodFormatter(""))
    ax.set_xlabel("seconds (build + mask; Cycles: both renders)")
    ax.set_ylabel("error = 1 - IoU against Cycles")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
