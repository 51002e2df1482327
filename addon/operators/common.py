"""What Umbra's build operators share: a poll that says what is missing, and a
per-caster loop with progress whose errors name the caster."""


#: What every operator that needs a light says when the scene has none.
NO_LIGHT = "The scene has no light: add a sun, spot or point light"


class InputsPollMixin:
    """Operators whose ``problem(context)`` returns a sentence for the user when their
    inputs are missing, "" otherwise; the poll shows it as the button's tooltip."""

    @classmethod
    def poll(cls, context):
        from ..core.errors import UmbraError
        if context.scene is None:
            return False
        try:
            problem = cls.problem(context)
        except UmbraError as err:
            # A poll never raises: a scene Umbra cannot read (NaN coordinates, a zero
            # scale) is the button's tooltip, as any other missing input is.
            problem = str(err)
        if problem:
            cls.poll_message_set(problem)
            return False
        return True


def as_rendered(execute):
    """An operator's ``execute`` run with the scene evaluated as a render evaluates it
    (addon.render_evaluation): the geometry it reads is the geometry Cycles renders, with
    the kernels' threads capped by the Threads setting (addon.core.jit).  An UmbraError
    that reaches it (a scene the readers refuse: NaN coordinates, a zero scale) is
    reported, and the operator cancelled."""
    import functools

    @functools.wraps(execute)
    def run(self, context):
        from ..core.errors import UmbraError
        from ..core.jit import use_threads
        from ..render_evaluation import as_rendered as evaluated
        use_threads(context.scene.umbra.threads)
        try:
            with evaluated(context):
                problem = light_on_problem(context)
                if problem:
                    self.report({'ERROR'}, problem)
                    return {'CANCELLED'}
                return execute(self, context)
        except UmbraError as err:
            self.report({'ERROR'}, str(err))
            return {'CANCELLED'}
    return run


def light_on_problem(context):
    """A sentence for the user when the chosen point light lies on a caster's surface
    (Cycles then shadows everything, and every method would be wrong), else ""."""
    from .. import scene_read
    light = scene_read.chosen_light(context.scene)
    if light is None or light.data.type == 'SUN':
        return ""
    return scene_read.placement(context.scene, context.evaluated_depsgraph_get(), light).light_on_problem(light.name)


def camera_problem(scene):
    """A sentence for the user when ``scene`` has no camera Umbra can render from, else ""."""
    if scene.camera is None:
        return "The scene has no camera to render from"
    if scene.camera.type != 'CAMERA' or scene.camera.data.type == 'PANO':
        return "The scene camera is panoramic; Umbra renders from perspective or orthographic cameras"
    return ""


def per_caster(context, casters, compute):
    """``[(caster, compute(caster))]`` with the window manager's progress shown.

    Everything is computed before the caller writes anything, so a failure leaves the
    scene as it was; an UmbraError is raised again with the caster's name in front.
    """
    import time

    from ..core.errors import UmbraError
    wm = context.window_manager
    wm.progress_begin(0, max(len(casters), 1))
    results = []
    start = last = time.perf_counter()
    try:
        for i, caster in enumerate(casters):
            try:
                results.append((caster, compute(caster)))
            except UmbraError as err:
                raise UmbraError(f"{caster.name}: {err}") from err
            wm.progress_update(i + 1)
            now = time.perf_counter()
            # Where bpy runs headless (the pipeline), a line a second on the console.
            if now - last > 1.0:
                last = now
                progress_line(f"casters {i + 1} of {len(casters)}", now - start)
    finally:
        wm.progress_end()
    return results


def progress_line(stage, seconds):
    """One console line for a stage of a long run (the pipeline's log, where bpy runs
    headless; Blender's own window shows the window manager's progress)."""
    print(f"umbra: {stage} ({seconds:.1f} s)", flush=True)
