"""Entry point for Blender users: ``blender --background --python pipeline/run.py -- compare ...``.

Blender passes its own arguments first; the pipeline's come after ``--``.
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from pipeline.cli import main  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
code = main(argv)
if code:
    sys.exit(code)
