"""Shared body of the dm_control-derived environments: an MJCF model whose joints are the state,
one actuator per action, ``dt / timestep`` physics steps per action and one reused renderer."""

from __future__ import annotations

import mujoco
import numpy as np

from .base import Env
from .mujoco_render import FrameRenderer, configure_fast_rendering


class MujocoEnv(Env):
    """State ``(qpos, qvel)``; ``step`` sets ``ctrl = clip(u)`` for ``dt`` seconds."""

    camera = "fixed"

    def __init__(self, xml: str, assets: dict, image_size: int = 64, renders: bool = True):
        """``renders=False``: no renderer (for :meth:`advance` and :meth:`place` only)."""
        self.model = mujoco.MjModel.from_xml_string(xml, assets)
        configure_fast_rendering(self.model)
        self.data = mujoco.MjData(self.model)
        self.image_size = image_size
        self._n_substeps = int(round(self.dt / self.model.opt.timestep))
        self._renderer = FrameRenderer(self.model, camera=self.camera, size=image_size) if renders else None

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        return self.set_state(np.concatenate([self.sample_position(rng), np.zeros(self.model.nv)]))

    def step(self, u: np.ndarray) -> np.ndarray:
        self.advance(u)
        return self._renderer.render(self.data)

    def advance(self, u: np.ndarray) -> None:
        """:meth:`step` without rendering (for learners that see the true state only)."""
        self.data.ctrl[:] = np.clip(np.asarray(u, dtype=np.float64), self.action_low, self.action_high)
        mujoco.mj_step(self.model, self.data, nstep=self._n_substeps)
        # mj_step leaves body poses at the start of its last substep: recompute them so the
        # frame shows the state after the action (I_{t+1} after u_t), not one substep before.
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> np.ndarray:
        return np.concatenate([self.data.qpos, self.data.qvel]).astype(np.float64)

    def set_state(self, state: np.ndarray) -> np.ndarray:
        self.place(state)
        return self._renderer.render(self.data)

    def place(self, state: np.ndarray) -> None:
        """:meth:`set_state` without rendering."""
        state = np.asarray(state, dtype=np.float64)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = state[: self.model.nq]
        self.data.qvel[:] = state[self.model.nq : self.model.nq + self.model.nv]
        mujoco.mj_forward(self.model, self.data)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
