"""The environment interface every simulated robot implements.

An environment is stepped with an action ``u_t`` and returns the frame ``I_{t+1}`` the
camera sees *after* that action (so an episode is ``I_0, u_0, I_1, u_1, ..., I_T``).
The true state is exposed for evaluation only; models never see it.
"""

from __future__ import annotations

import abc

import numpy as np


class Env(abc.ABC):
    """A fixed-camera robot with ``action_dim`` actions in [-1, 1] and a known ``dt``."""

    #: Registry name, e.g. ``"point_mass"``.
    name: str
    #: Seconds between two frames (one control step).
    dt: float
    action_dim: int
    #: Names of the configuration coordinates (what the latent ``x`` should recover).
    position_names: tuple[str, ...]
    #: The coordinates :meth:`goal_distance` counts; ``None``: all of ``position_names``.
    goal_names: tuple[str, ...] | None = None
    image_size: int = 64
    #: Goal distance (in :meth:`goal_distance` units) under which control counts as a success.
    success_threshold: float
    #: Unit of :meth:`goal_distance`, for plots.
    distance_unit: str = "m"
    #: Raised whenever a change makes one state or action give other frames or dynamics; data sets
    #: and runs record it, and a run is only controlled in the revision its data were collected in.
    revision: int = 1
    #: ``revision`` -> what changed in it (for the mismatch error).
    revision_notes: dict[int, str] = {}
    #: What this simulator changes from the paper's environment, by the keys of docs/model.md's table
    #: of departures (``nvae config ENV`` prints it).
    departures: str = ""

    @property
    def action_low(self) -> np.ndarray:
        return -np.ones(self.action_dim)

    @property
    def action_high(self) -> np.ndarray:
        return np.ones(self.action_dim)

    @abc.abstractmethod
    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Start at a random state drawn with ``rng``; return the first frame ``I_0``."""

    @abc.abstractmethod
    def step(self, u: np.ndarray) -> np.ndarray:
        """Apply ``u`` (clipped to the action bounds) for ``dt`` seconds; return the next frame."""

    @abc.abstractmethod
    def state(self) -> np.ndarray:
        """The true state ``(position..., velocity...)`` as float64, for evaluation only."""

    @abc.abstractmethod
    def set_state(self, state: np.ndarray) -> np.ndarray:
        """Put the system in ``state`` and return the frame the camera sees there."""

    @abc.abstractmethod
    def sample_position(self, rng: np.random.Generator) -> np.ndarray:
        """A random configuration (position) inside the allowed range."""

    @property
    @abc.abstractmethod
    def position_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Low and high bounds of every configuration coordinate."""

    def position(self) -> np.ndarray:
        """The configuration part of :meth:`state`."""
        return self.state()[: len(self.position_names)]

    def render_position(self, position: np.ndarray) -> np.ndarray:
        """Frame of the system at rest at ``position`` (how goal images are made).

        The current state is restored afterwards.
        """
        saved = self.state()
        d = len(self.position_names)
        frame = self.set_state(np.concatenate([position, np.zeros(len(saved) - d)]))
        self.set_state(saved)
        return frame

    def demonstrator(self):
        """The task's scripted demonstrator, a callable ``true state -> action`` with ``reset()``;
        environments without a scripted task raise ``NotImplementedError``."""
        raise NotImplementedError(f"{self.name} has no scripted demonstrations")

    def demo_start(self, rng: np.random.Generator) -> np.ndarray:
        """The configuration a demonstration starts from."""
        raise NotImplementedError(f"{self.name} has no scripted demonstrations")

    def goal_distance(self, position: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """True distance between configurations (Euclidean over the last axis)."""
        return np.linalg.norm(np.asarray(position) - np.asarray(goal), axis=-1)

    def task_precision(self, state: np.ndarray, goal: np.ndarray) -> dict | None:
        """How a controlled episode that ended in ``state`` meets the precision its task needs,
        for goal configuration ``goal``; ``None`` where the environment has no such task."""
        return None

    @abc.abstractmethod
    def close(self) -> None:
        """Release the renderer."""
