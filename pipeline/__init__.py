"""Umbra's headless harness: built-in scenes, the Cycles reference, comparisons, benchmarks.

No algorithm lives here: the harness calls the same operators and core functions a
Blender user calls.
"""
