import numpy as np

from newtonian_vae.imitation.fsm import from_segmentation, runs


def test_runs_merge_short_blips():
    labels = np.array([2, 2, 2, 2, 0, 2, 2, 0, 0, 0, 0, 1, 0, 0, 1, 1, 1])
    assert runs(labels, min_length=3) == [(2, 0, 7), (0, 7, 14), (1, 14, 17)]
    assert runs(np.array([1, 0, 0, 0]), min_length=2) == [(0, 0, 4)]


def _demo(order, goals, rng, per=20):
    """Latents that move to each goal of ``order`` in turn, ``per`` frames per goal, resting at
    the end of each segment; and the segmentation that goes with them (frame ``t`` is labelled
    by the goal its action ``t`` heads for, as the responsibilities label a demonstration)."""
    z, segs, x = [], [], rng.uniform(-1, 1, 2)
    for k, c in enumerate(order):
        for _ in range(per):
            z.append(x.copy())
            x = x + 0.3 * (goals[c] - x)
        segs.append((c, k * per, (k + 1) * per))
    z = np.array(z)
    speed = np.r_[0.0, np.linalg.norm(np.diff(z, axis=0), axis=1) / 0.1]
    return segs, z, speed


def test_order_and_termination_come_from_the_segmentation():
    goals = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
    rng = np.random.default_rng(0)
    demos = [_demo([2, 0, 1], goals, rng) for _ in range(4)] + [_demo([2, 1, 0], goals, rng)]
    fsm = from_segmentation(*map(list, zip(*demos, strict=True)), goals)
    assert fsm.order == [2, 0, 1]
    assert [t.component for t in fsm.termination] == [2, 0]
    assert fsm.transitions[(2, 0)] == 4 and fsm.transitions[(2, 1)] == 1
    # The demonstrations switched at rest next to the goal: a small radius and speed.
    for t in fsm.termination:
        assert 0 < t.radius < 0.01 and t.speed < 0.1 and t.dwell >= 1
    # A rollout starting where the demonstrations started begins with the first goal.
    assert fsm.initial_state(demos[0][1][0]) == 0


def test_initiation_sets_skip_reached_goals():
    goals = np.array([[1.0, 0.0], [0.0, 1.0]])
    rng = np.random.default_rng(1)
    demos = [_demo([0, 1], goals, rng) for _ in range(3)]
    fsm = from_segmentation(*map(list, zip(*demos, strict=True)), goals)
    assert fsm.order == [0, 1]
    # Starting at rest on goal 0, inside the set where the demonstrations began goal 1.
    assert fsm.initial_state(goals[0]) == 1
