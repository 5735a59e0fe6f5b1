"""Policies that imitation produces. Each has an ``observation`` (``"latent"``: the posterior mean
of the current frame; ``"state"``: the true proprioceptive state), ``reset(obs)`` at the start
of a rollout and ``__call__(obs) -> u``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..envs.reacher_task import ScriptedReacher
from .fsm import GoalFSM
from .mdn import FittedMDN


class SwitchingPPolicy:
    """The FSM's current goal's P-controller, ``u = clip(K_n (x_n^goal - x))`` (eq. mdn).

    The FSM moves on when its termination condition holds on the current frame; the latent
    speed is the finite difference of the last two frames, as in the demonstrations.
    """

    observation = "latent"

    def __init__(
        self, mdn: FittedMDN, fsm: GoalFSM, dt: float, low: np.ndarray, high: np.ndarray, consecutive: bool = True
    ):
        """``consecutive``: the termination condition must hold on ``dwell`` frames in a row;
        ``False``: on ``dwell`` frames since the goal became current."""
        self.mdn, self.fsm, self.dt, self.consecutive = mdn, fsm, dt, consecutive
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        self.goals = mdn.goals_normalised()
        self.reset(None)

    def reset(self, x0) -> None:
        self.prev, self.count = None, 0
        self.state = 0 if x0 is None else self.fsm.initial_state(self.mdn.normalise(x0))
        #: FSM state (position in ``fsm.order``) at every call, for plots.
        self.history: list[int] = []

    @property
    def component(self) -> int:
        return self.fsm.order[self.state]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        z = self.mdn.normalise(x)
        speed = 0.0 if self.prev is None else float(np.linalg.norm(z - self.prev)) / self.dt
        self.prev = z
        if self.state < len(self.fsm.termination):
            term = self.fsm.termination[self.state]
            if np.linalg.norm(z - self.goals[term.component]) <= term.radius and speed <= term.speed:
                self.count += 1
                if self.count >= term.dwell:
                    self.state, self.count = self.state + 1, 0
            elif self.consecutive:
                self.count = 0
        self.history.append(self.state)
        return np.clip(self.mdn.action(x, self.component), self.low, self.high)


class SingleP:
    """One component's P-law alone, ``u = clip(K_n (x_n^goal - x))``: where a goal takes the arm."""

    observation = "latent"

    def __init__(self, mdn: FittedMDN, n: int, low: np.ndarray, high: np.ndarray):
        self.mdn, self.n, self.low, self.high = mdn, n, np.asarray(low, float), np.asarray(high, float)

    def reset(self, x0) -> None:
        pass

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.clip(self.mdn.action(x, self.n), self.low, self.high)


class DemonstratorPolicy:
    """The scripted true-state demonstrator (``envs.reacher_task.ScriptedReacher``) as a rollout
    policy: Table 1's ceiling, scored on the same starts and noise as the imitators."""

    observation = "state"

    def __init__(self, scripted=None):
        """``scripted``: the environment's demonstrator (``env.demonstrator()``), else the reacher's."""
        self.scripted = scripted if scripted is not None else ScriptedReacher()

    def reset(self, state) -> None:
        self.scripted.reset()

    def __call__(self, state: np.ndarray) -> np.ndarray:
        return self.scripted(state)


@dataclass
class SwitchingP:
    """The switching-P method fitted to demonstrations: the mixture, the FSM over its goals, each
    demonstration's segmentation and, with ``--components auto``, the selection's scores."""

    mdn: FittedMDN
    fsm: GoalFSM
    labels: list[np.ndarray]
    selection: list[dict] | None
