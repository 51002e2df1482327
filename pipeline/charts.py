"""Charts of the comparison: seconds against error; and the one way every chart of the
pipeline is drawn and saved (:func:`figure`)."""
import contextlib
import os

# Headless: no display, so matplotlib must draw to files only.
os.environ.setdefault("MPLBACKEND", "Agg")


@contextlib.contextmanager
def figure(path, figsize=(6, 4), ncols=1):
    """``with figure(path) as (fig, ax):`` draw, and the chart is laid out and saved as
    ``path`` (110 dpi) and closed; with ``ncols`` > 1, ``ax`` is the row of axes."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, ncols, figsize=figsize, dpi=110) if ncols > 1 else \
        plt.subplots(figsize=figsize, dpi=110)
    try:
        yield fig, ax
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)


def speed_accuracy_chart(path, rows, reference_seconds, title):
    """Seconds (log) against error (1 - IoU), one point per method run, Cycles marked.

    ``rows`` are results.json method entries; only those with status ok are drawn.
    """
    from matplotlib.ticker import LogLocator, StrMethodFormatter

    from .report import row_label
    with figure(path) as (fig, ax):
        for row in rows:
            if row["status"] != "ok":
                continue
            seconds = row["seconds_build"] + row["seconds_mask"]
            ax.scatter([seconds], [1.0 - row["iou"]], s=40, label=f"{row_label(row)} ({seconds:.3g} s)")
        ax.scatter([reference_seconds], [0.0], marker="*", s=160, color="black",
                   label=f"Cycles reference ({reference_seconds:.3g} s)")
        ax.set_xscale("log")
        # Plain seconds on the log axis; the default minor labels collide.
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
        ax.xaxis.set_minor_formatter(StrMethodFormatter(""))
        ax.set_xlabel("seconds (build + mask; Cycles: both renders)")
        ax.set_ylabel("error = 1 - IoU against Cycles")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="best")
