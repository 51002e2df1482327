"""argparse types for the command line: every argument checked (kind and range) before
any work, so that a wrong one is an ``umbra: ...`` line and exit code 2, never a
traceback or a run that goes on for minutes (issue 16)."""
import argparse
import math
import os

#: Image sides the pipeline renders and rasterizes: Blender clamps far larger sizes
#: (65536) on its own, and past 4096 one mask's arrays alone take gigabytes.
MIN_PIXELS, MAX_PIXELS = 8, 4096
#: Shadow-map sizes: the add-on's own setting's range.
MIN_MAP, MAX_MAP = 64, 4096
#: Cycles bake texture sizes.
MIN_BAKE, MAX_BAKE = 16, 8192


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors read ``umbra: ...`` (exit code 2)."""

    def error(self, message):
        self.print_usage()
        self.exit(2, f"umbra: {self.prog.removeprefix('python -m pipeline').strip() or 'pipeline'}: {message}\n")


def bounded_int(low, high=None, what="a number"):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a whole number ({what})") from None
        if value < low or (high is not None and value > high):
            span = f"between {low} and {high}" if high is not None else f"at least {low}"
            raise argparse.ArgumentTypeError(f"{what} must be {span}, not {value}")
        return value
    parse.__name__ = what
    return parse


def positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"the light size must be a positive number, not {text}")
    return value


def int_list(low, high=None, what="sizes"):
    one = bounded_int(low, high, what)

    def parse(text):
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"give one or more {what}, comma-separated")
        out = []
        for t in items:
            try:
                # "1e5" is a whole number too, as the old parser took it.
                number = float(t)
                t = str(int(number)) if math.isfinite(number) and number.is_integer() else t
            except ValueError:
                pass
            out.append(one(t))
        return out
    parse.__name__ = what
    return parse


def name_list(known, what):
    """A comma-separated list of names, each one of ``known()`` (called lazily)."""
    def parse(text):
        names = [t.strip() for t in text.split(",") if t.strip()]
        choices = list(known())
        unknown = [n for n in names if n not in choices]
        if not names or unknown:
            raise argparse.ArgumentTypeError(f"unknown {what} {', '.join(repr(n) for n in unknown) or '(none given)'}"
                                             f"; known: {', '.join(choices)}")
        return names
    parse.__name__ = what
    return parse


def shard(text):
    """``I/N`` with 1 <= I <= N."""
    parts = text.split("/")
    try:
        i, n = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not I/N (say 1/4: the first of four shards)") from None
    if n < 1 or not 1 <= i <= n:
        raise argparse.ArgumentTypeError(f"shard {text}: N must be at least 1 and I between 1 and N")
    return i, n


def out_dir(text):
    """A folder that is, or can be made, writable; it is not created here."""
    path = os.path.abspath(text)
    if os.path.exists(path) and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"'{text}' is a file, not a folder")
    parent = path
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write to '{text}' ('{parent}' is not writable)")
    return text


def scene_arg(text):
    """A built-in scene name or an existing file (opened later; a corrupt one is an
    error then)."""
    from .scenes import BUILTIN
    if text in BUILTIN or os.path.isfile(text):
        return text
    raise argparse.ArgumentTypeError(f"Unknown scene '{text}': give a .blend path or one of {', '.join(BUILTIN)}")


def builtin_scene(text):
    from .scenes import BUILTIN
    if text not in BUILTIN:
        raise argparse.ArgumentTypeError(f"unknown scene '{text}'; built-in scenes: {', '.join(BUILTIN)}")
    return text


def methods_known():
    from .methods import METHODS
    return METHODS


def soft_methods_known():
    from .soft import SOFT_METHODS
    return SOFT_METHODS


def sweeps_known():
    from .stability import SWEEPS
    return SWEEPS


def scenes_known():
    from .scenes import BUILTIN
    return BUILTIN


pixels = bounded_int(MIN_PIXELS, MAX_PIXELS, "the image side in pixels")
