"""Umbra's algorithms in pure numpy.

Nothing in this package imports bpy or mathutils, so every function here runs and is
tested in a plain Python process.  Shapes follow fixed letters in the docstrings:
vertices ``(n, 3) float64``, faces ``(m, 3) int64``, images ``(h, w)``.
"""
