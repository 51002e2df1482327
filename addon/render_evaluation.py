"""Scenes evaluated as a render evaluates them.

Python gets only the viewport's depsgraph, and the viewport may evaluate a scene
differently from a render: a Subdivision Surface modifier at its viewport level (1 by
default) rather than its render level (2), a modifier shown in renders only, a curve's
or a metaball's viewport resolution, the viewport's simplify settings, an object
disabled in viewports.  Every Umbra method reads the scene inside :class:`as_rendered`,
which sets those viewport settings to the render's for the duration and puts them back,
so that its geometry is the geometry Cycles renders.
"""

#: A curve's (or surface's, or text's) ``(viewport, render)`` resolutions.
_CURVE_RESOLUTIONS = (("resolution_u", "render_resolution_u"), ("resolution_v", "render_resolution_v"))


def _render_settings(scene):
    """``(owner, name, value)`` for every viewport setting that differs from a render's."""
    out = []
    r = scene.render
    if r.use_simplify:
        out += [(r, "simplify_subdivision", r.simplify_subdivision_render),
                (r, "simplify_child_particles", r.simplify_child_particles_render)]
    for obj in scene.objects:
        if obj.hide_render:
            continue
        if obj.hide_viewport:
            out.append((obj, "hide_viewport", False))
        for mod in getattr(obj, "modifiers", ()):
            if mod.show_viewport != mod.show_render:
                out.append((mod, "show_viewport", mod.show_render))
            if hasattr(mod, "render_levels") and hasattr(mod, "levels") and mod.levels != mod.render_levels:
                out.append((mod, "levels", mod.render_levels))
        data = obj.data
        if obj.type in {'CURVE', 'SURFACE', 'FONT'}:
            for viewport, render in _CURVE_RESOLUTIONS:
                value = getattr(data, render, 0)
                # A render resolution of 0 means "as in the viewport".
                if value and getattr(data, viewport) != value:
                    out.append((data, viewport, value))
        elif obj.type == 'META':
            if data.resolution != data.render_resolution:
                out.append((data, "resolution", data.render_resolution))
    return [(owner, name, value) for owner, name, value in out if getattr(owner, name) != value]


class as_rendered:
    """``with as_rendered(context):`` the scene's viewport evaluation matches a render's
    (see the module).  Nested blocks share the outer one; settings already equal are not
    touched, so a scene that needs nothing costs no re-evaluation."""

    _depth = 0

    def __init__(self, context):
        self.context = context
        self.scope = None

    def __enter__(self):
        from .overrides import temporarily
        as_rendered._depth += 1
        if as_rendered._depth > 1:
            return self
        changes = _render_settings(self.context.scene)
        if changes:
            self.scope = temporarily(changes)
            self.scope.__enter__()
            self.context.view_layer.update()
        return self

    def __exit__(self, *exc):
        as_rendered._depth -= 1
        if self.scope is not None:
            self.scope.__exit__(*exc)
            self.scope = None
            self.context.view_layer.update()
        return False
