"""A finite-state machine over the goals, read off the demonstrations' segmentation (section 5.1).

Each demonstration is segmented into runs of the active mixture component (the argmax of the
responsibilities, short runs merged into their neighbours; runs that never come near their own
goal are the transit between two goals and join the run after them, :func:`drop_transits`). From
the runs:

* **order**: the most frequent first component, then from each component its most frequent
  successor, until a component has none or repeats;
* **termination conditions** of each non-final goal: the largest normalised latent distance to
  the goal and the largest latent speed over the last few frames before the demonstrations
  switched to the next component (the latent speed of a resting arm is not zero: encoding
  jitters, so one frame's speed is too strict a bound), and the number of consecutive frames
  within both before the switch
  (the median dwell; rollouts count them since the goal became current, see
  :class:`~newtonian_vae.imitation.policies.SwitchingPPolicy`);
* **initiation sets** of each state: the centre and radius of the latents where runs of its
  component began in the FSM's order (as first runs, or right after the previous state's
  component), for a goal after the first at least the previous goal's termination radius. A
  rollout starts in the latest state whose initiation set holds its first latent, else in the
  first state.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field

import numpy as np


def runs(labels: np.ndarray, min_length: int = 3) -> list[tuple[int, int, int]]:
    """``(component, start, stop)`` runs of ``labels (T,)``; runs shorter than ``min_length``
    are merged into the run before them (the first run into the one after it)."""
    out: list[list[int]] = []
    for t, c in enumerate(np.asarray(labels).tolist()):
        if out and out[-1][0] == c:
            out[-1][2] = t + 1
        else:
            out.append([c, t, t + 1])
    changed = True
    while changed and len(out) > 1:
        changed = False
        for i, (_, a, b) in enumerate(out):
            if b - a < min_length:
                if i > 0:
                    out[i - 1][2] = b
                else:
                    out[1][1] = a
                del out[i]
                changed = True
                break
        out = _join_equal(out)
    return [tuple(r) for r in out]


def _join_equal(segments: list[list[int]]) -> list[list[int]]:
    """Adjacent runs of one component joined into one."""
    joined: list[list[int]] = []
    for r in segments:
        if joined and joined[-1][0] == r[0]:
            joined[-1][2] = r[2]
        else:
            joined.append(r)
    return joined


def drop_transits(
    segments: list[tuple[int, int, int]], z: np.ndarray, goals: np.ndarray, ratio: float = 0.5
) -> list[tuple[int, int, int]]:
    """``segments`` without the runs whose closest approach to their own goal is farther than
    ``ratio`` times that goal's distance to the nearest other goal: the arm passes through a
    component's region on its way between two other goals without visiting it. Each such run
    joins the run after it (the last one, the run before it). ``z (T, D)`` and ``goals (N, D)``
    normalised. The distances measured on the reacher: docs/imitation.md, "Departures"."""
    if len(goals) < 2:
        return list(segments)
    gap = [min(np.linalg.norm(goals[c] - goals[o]) for o in range(len(goals)) if o != c) for c in range(len(goals))]
    out = [list(r) for r in segments]
    k = 0
    while len(out) > 1 and k < len(out):
        c, a, b = out[k]
        if np.linalg.norm(z[a:b] - goals[c], axis=-1).min() > ratio * gap[c]:
            if k + 1 < len(out):
                out[k + 1][1] = a
            else:
                out[k - 1][2] = b
            del out[k]
            out, k = _join_equal(out), 0
        else:
            k += 1
    return [tuple(r) for r in out]


@dataclass
class Termination:
    """Leave goal ``component`` once the latent has stayed within ``radius`` of it, at a speed
    at most ``speed`` (normalised units per second), for ``dwell`` consecutive frames."""

    component: int
    radius: float
    speed: float
    dwell: int


@dataclass
class Initiation:
    component: int
    center: list[float]
    radius: float


@dataclass
class GoalFSM:
    """States are positions in ``order``; the last one has no termination (it holds its goal)."""

    order: list[int]
    termination: list[Termination]
    initiation: list[Initiation]
    #: How often each ``(component, next component)`` switch was seen in the demonstrations.
    transitions: dict = field(default_factory=dict)

    def initial_state(self, z0: np.ndarray) -> int:
        """The latest state whose initiation set holds ``z0``, else the first."""
        by_component = {i.component: i for i in self.initiation}
        for k in reversed(range(len(self.order))):
            init = by_component.get(self.order[k])
            if init is not None and np.linalg.norm(np.asarray(z0) - init.center) <= init.radius:
                return k
        return 0

    def summary(self) -> dict:
        return {
            "order": self.order,
            "termination": [asdict(t) for t in self.termination],
            "initiation": [asdict(i) for i in self.initiation],
            "transitions": [{"from": a, "to": b, "count": n} for (a, b), n in self.transitions.items()],
        }


def from_segmentation(
    segmentations: list[list[tuple[int, int, int]]],
    z: list[np.ndarray],
    speed: list[np.ndarray],
    goals: np.ndarray,
    settle: int = 3,
) -> GoalFSM:
    """The FSM of demonstrations with runs ``segmentations[i]``, normalised latents ``z[i] (T, D)``
    and latent speeds ``speed[i] (T,)``, over goals ``(N, D)`` (normalised). The termination
    thresholds are the largest distance and speed over the last ``settle`` frames before each
    switch (the frame where the demonstration switched included)."""
    if not segmentations or not any(segmentations):
        raise ValueError("no segmented demonstration to build a finite-state machine from")
    firsts = Counter(s[0][0] for s in segmentations if s)
    transitions: Counter = Counter()
    for s in segmentations:
        for (a, _, _), (b, _, _) in zip(s[:-1], s[1:], strict=True):
            transitions[(a, b)] += 1
    order = [_most_common(firsts)]
    while True:
        successors = Counter({b: n for (a, b), n in transitions.items() if a == order[-1] and b not in order})
        if not successors:
            break
        order.append(_most_common(successors))
    termination = []
    for a, b in zip(order[:-1], order[1:], strict=True):
        errors, speeds, switch_at = [], [], []
        for s, zi, si in zip(segmentations, z, speed, strict=True):
            for (c0, _, _), (c1, start, _) in zip(s[:-1], s[1:], strict=True):
                if (c0, c1) == (a, b):
                    tail = slice(max(0, start - settle + 1), start + 1)
                    errors.append(float(np.linalg.norm(zi[tail] - goals[a], axis=-1).max()))
                    speeds.append(float(si[tail].max()))
                    switch_at.append((zi, si, start))
        radius, top = max(errors), max(speeds)
        dwells = []
        for zi, si, start in switch_at:
            k = start
            while k >= 0 and np.linalg.norm(zi[k] - goals[a]) <= radius and si[k] <= top:
                k -= 1
            dwells.append(start - k)
        termination.append(Termination(a, radius, top, int(max(1, np.median(dwells)))))
    initiation = []
    for k, c in enumerate(order):
        # Where runs of c began in the FSM's order: as first runs (k = 0) or after order[k - 1].
        begun = []
        for s, zi in zip(segmentations, z, strict=True):
            for j, (cj, start, _) in enumerate(s):
                if cj == c and (j == 0 if k == 0 else j > 0 and s[j - 1][0] == order[k - 1]):
                    begun.append(zi[start])
        center = np.mean(begun, 0)
        radius = float(np.max(np.linalg.norm(np.asarray(begun) - center, axis=1)))
        if k > 0:  # at least the region where the previous goal's run terminates
            radius = max(radius, termination[k - 1].radius)
        initiation.append(Initiation(c, center.tolist(), radius))
    return GoalFSM(order, termination, initiation, dict(transitions))


def _most_common(counts: Counter) -> int:
    """The most frequent key; ties go to the smallest key (deterministic)."""
    top = max(counts.values())
    return min(k for k, n in counts.items() if n == top)
