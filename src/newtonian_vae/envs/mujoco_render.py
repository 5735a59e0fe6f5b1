"""One reused offscreen renderer per environment, with the 64x64 settings fixed.

Shadows, reflections, skybox and multisampling are off: they cost most of the render time
and carry no information at 64x64. These settings change the pixels, so they are fixed
here for every environment and never exposed as options.

A renderer left open is closed at interpreter exit, before the modules are torn down: left to
mujoco's own ``__del__`` it would free its EGL context after the EGL bindings are gone and print
``Exception ignored`` tracebacks.
"""

from __future__ import annotations

import atexit
import functools
import weakref

import mujoco
import numpy as np


def configure_fast_rendering(model: mujoco.MjModel) -> None:
    """Turn off multisampling; must run before the first render of ``model``."""
    model.vis.quality.offsamples = 0


class FrameRenderer:
    """Renders ``size x size`` RGB uint8 frames from one named camera."""

    def __init__(self, model: mujoco.MjModel, camera: str | mujoco.MjvCamera, size: int = 64):
        """``camera``: a camera name of the model, or a free ``MjvCamera``."""
        self._renderer = mujoco.Renderer(model, height=size, width=size)
        self._camera = camera
        self._option = mujoco.MjvOption()
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        # Registered after the GL context exists, so it runs before mujoco's atexit eglTerminate
        # (atexit runs last-in first-out); a weak reference, so an unclosed renderer can still be freed.
        self._close_at_exit = functools.partial(_close_if_alive, weakref.ref(self))
        atexit.register(self._close_at_exit)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self._camera, scene_option=self._option)
        # update_scene resets the scene flags from the model's defaults in some versions.
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            atexit.unregister(self._close_at_exit)
            self._renderer.close()
            self._renderer = None


def _close_if_alive(ref: weakref.ref) -> None:
    renderer = ref()
    if renderer is not None:
        renderer.close()
