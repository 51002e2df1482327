"""Shared fixtures.  bpy is imported once per test process (it cannot be reloaded)."""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)


@pytest.fixture(scope="session")
def bpy_module():
    bpy = pytest.importorskip("bpy")
    from pipeline.blender_env import ensure_addon
    ensure_addon()
    return bpy


@pytest.fixture
def scene(bpy_module):
    """An empty scene, reset before each test so that no test sees another's objects."""
    from pipeline.scene_build import empty_scene
    return empty_scene()
