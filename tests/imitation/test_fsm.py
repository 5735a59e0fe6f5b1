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


def test_a_run_that_never_nears_its_goal_is_transit_and_joins_the_next():
    """The arm leaves goal 0 for goal 1 through goal 2's region: the run labelled 2 on the way
    never comes near goal 2, so it is transit, and the FSM's order is 0 -> 1 -> 2, not 0 -> 2 -> 1."""
    from newtonian_vae.imitation.fsm import drop_transits

    goals = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.8]])
    z = np.concatenate(
        [
            np.zeros((10, 2)),
            np.linspace([0.1, 0.1], [0.9, 0.1], 8),
            np.tile(goals[1], (10, 1)),
            np.linspace(goals[1], goals[2], 6),
            np.tile(goals[2], (10, 1)),
        ]
    )
    segments = [(0, 0, 10), (2, 10, 18), (1, 18, 28), (2, 28, 44)]
    kept = drop_transits(segments, z, goals)
    assert kept == [(0, 0, 10), (1, 10, 28), (2, 28, 44)]
    speed = np.zeros(len(z))
    assert from_segmentation([segments], [z], [speed], goals).order == [0, 2, 1]  # the transit read as a visit
    assert from_segmentation([kept], [z], [speed], goals).order == [0, 1, 2]
    assert drop_transits(kept, z, goals) == kept  # every run visits its goal: unchanged
    last = [(0, 0, 10), (1, 10, 18)]  # a last run that is transit joins the run before it
    assert drop_transits(last, np.concatenate([np.zeros((10, 2)), np.full((8, 2), 0.2)]), goals) == [(0, 0, 18)]
