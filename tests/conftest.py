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


_EXIT_STATUS = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


def pytest_unconfigure(config):
    """End the bpy-module test process with pytest's own status, without the C++ static
    destructors of a bpy that was never shut down.

    Why: some object of the session (a fixture's cached value, a test module's closure)
    still holds the ``bpy`` module when the interpreter ends, so Blender's own shutdown
    (``WM_exit``) never runs, and its static destructors then run with Blender still up:
    bpy 4.5's audio ``GlobalState`` destructor waits for ever on a thread that was never
    stopped (no CPU time; seen with gdb), and 4.2's crashes (exit 139).
    ``addon.compat.unregister_at_exit`` handles the pipeline's own processes; a whole test
    session holds more than it can drop.  The results, the summary line and pytest's cache
    are all written by now (this hook runs after the session's report).
    """
    if not _EXIT_STATUS or "bpy" not in sys.modules:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_EXIT_STATUS[-1])
