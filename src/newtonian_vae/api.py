"""The Python API: a trained run, numpy frames in, numpy latents and actions out.

    import newtonian_vae

    run = newtonian_vae.load_run("RUN")            # written by: nvae train DATA --out RUN
    x = run.encode(frame)                          # uint8 RGB (H, W, 3) -> x (D,); (N, H, W, 3) -> (N, D)
    controller = run.controller(goal_frame, gains=(8, 2, 0.5))
    action = controller.act(frame)                 # or controller(frame): eq. (1) on the run's latent

A frame is what the run was trained on: uint8, RGB, ``(H, W, 3)``, values 0-255; one of another
size is resized to ``run.config.image_size`` with area averaging, as ``nvae import`` resizes
recorded frames, and any other dtype is refused in one line
(:func:`newtonian_vae.export.runtime.as_frames`). The controller is the one ``nvae control`` and an
``nvae export``-ed policy run (:class:`~newtonian_vae.control.pid.PID` on the latent axes of the
checkpoint, in units of the latent's range), so its actions are theirs for the same gains.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from .control.evaluate import OnAxes, latent_half_range
from .control.pid import PID, PIDGains
from .data.episodes import load
from .envs import names
from .export.runtime import as_frames
from .export.write import action_bounds
from .train.run_files import load_model


def load_run(path: str | Path, device: str = "cpu") -> Run:
    """The run at ``path`` (a folder written by ``nvae train``): its model of the last checkpoint,
    in eval mode on ``device``, and its resolved config. A folder that is not a run, or has no
    readable checkpoint, raises :class:`~newtonian_vae.errors.UserError` in one line."""
    model, config, state = load_model(Path(path), device)
    return Run(Path(path), model, config, state)


class Run:
    """A trained run. Attributes: ``path``; ``config``, the resolved
    :class:`~newtonian_vae.train.config.RunConfig` (``env``, ``dt``, ``image_size``, ``action_dim``,
    ``model`` and the model's and training's settings, as in ``RUN/config.json``); ``model``, the
    :class:`~newtonian_vae.models.base.LatentModel` (PyTorch, eval mode); ``latent_dim`` ``D``; and
    ``latent_stats``, the checkpoint's latent axes, signs and 1st/99th percentiles the controller uses."""

    def __init__(self, path: Path, model, config, state: dict):
        self.path, self.model, self.config = path, model, config
        self.latent_dim = model.latent_dim
        self.latent_stats = state["latent_stats"]
        self._bounds = None

    def __repr__(self) -> str:
        c = self.config
        return (
            f"Run({str(self.path)!r}, env={c.env!r}, model={c.model!r}, image_size={c.image_size}, D={self.latent_dim})"
        )

    @torch.no_grad()
    def encode(self, frames: np.ndarray) -> np.ndarray:
        """Posterior means: ``x (D,)`` float32 of one frame ``(H, W, 3)``, ``(N, D)`` of a batch
        ``(N, H, W, 3)``; uint8 RGB, resized when not ``image_size`` square (see the module's docstring)."""
        frames, single = as_frames(frames, self.config.image_size)
        device = next(self.model.parameters()).device
        frames = np.require(frames, requirements=["W"])  # torch warns on read-only arrays (a loaded data set)
        x = self.model.encode_mean(torch.from_numpy(frames).to(device)).cpu().numpy()
        return x[0] if single else x

    @property
    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low (du,), high (du,))``: the environment's action bounds, or for recorded data (no
        simulator) the smallest and largest recorded action per dimension, as ``nvae export`` writes."""
        if self._bounds is None:
            episodes = None if self.config.env in names() else load(self.config.data)
            low, high, _ = action_bounds(self.config, episodes)
            self._bounds = np.asarray(low, float), np.asarray(high, float)
        return self._bounds

    def controller(
        self,
        goal_frame: np.ndarray | None = None,
        gains: PIDGains | Sequence[float] | str | None = None,
        goal_latent: np.ndarray | None = None,
        anti_windup: bool = True,
    ) -> Controller:
        """A PID controller (eq. 1) from frames to the goal ``goal_frame`` (uint8 RGB ``(H, W, 3)``)
        or ``goal_latent (D,)``. ``gains``: :class:`~newtonian_vae.control.pid.PIDGains`,
        ``(K_p, K_i, K_d)`` (``(K_p,)`` is P-control) or ``"8,2,0.5"``; default the paper's
        ``8, 2, 0.5``. The error is in units of the latent's range and the actions are clipped
        to :attr:`action_bounds`."""
        if (goal_frame is None) == (goal_latent is None):
            raise ValueError("give one goal: goal_frame (a uint8 RGB frame) or goal_latent (D,)")
        if gains is None:
            gains = PIDGains()
        elif isinstance(gains, str):
            gains = PIDGains.parse(gains)
        elif not isinstance(gains, PIDGains):
            values = [float(g) for g in gains]
            if not 1 <= len(values) <= 3:
                raise ValueError(f"gains must be (K_p[, K_i, K_d]), got {gains!r}")
            gains = PIDGains(*values, *[0.0] * (3 - len(values)))
        stats = self.latent_stats
        axes = stats.get("axes", list(range(self.latent_dim)))
        signs = stats.get("signs", [1] * len(axes))
        low, high = self.action_bounds
        pid = PID(gains, self.config.dt, low, high, anti_windup, latent_half_range(stats)[axes])
        x_goal = self.encode(goal_frame) if goal_latent is None else goal_latent
        return Controller(self, OnAxes(pid, axes, signs), np.asarray(x_goal, np.float64))


class Controller:
    """``frame -> action``: :meth:`act` (or calling it) on one uint8 RGB frame ``(H, W, 3)`` gives
    the action ``(du,)``. The PID's memory (error sum, last error) carries from one call to the
    next: :meth:`reset` at the start of an episode. ``x_goal (D,)`` is the goal's latent and
    ``gains`` the :class:`~newtonian_vae.control.pid.PIDGains`."""

    def __init__(self, run: Run, policy: OnAxes, x_goal: np.ndarray):
        self.run, self.policy, self.x_goal = run, policy, x_goal
        self.gains = policy.controller.gains

    def act(self, frame: np.ndarray) -> np.ndarray:
        """The action ``(du,)`` for one frame ``(H, W, 3)``."""
        x = self.run.encode(frame)
        if x.ndim != 1:
            raise ValueError(f"frame of shape {np.shape(frame)}: the controller acts on one uint8 RGB frame (H, W, 3)")
        return self.policy(x.astype(np.float64), self.x_goal)

    __call__ = act

    def reset(self) -> None:
        """Clear the PID's memory: the next frame starts an episode."""
        self.policy.reset()
