import numpy as np
import pytest

from newtonian_vae.data.demos import record_demonstrations
from newtonian_vae.envs import make
from newtonian_vae.envs.reacher import (
    BALL_POSITIONS,
    SHOULDER_RANGE,
    WRIST_RANGE,
    forward_kinematics,
    inverse_kinematics,
)
from newtonian_vae.envs.reacher_task import (
    NOISE_STD,
    REACH_TOLERANCE,
    SPEED_TOLERANCE,
    demo_start,
    sequential_reward,
)


@pytest.fixture(scope="module")
def reacher():
    env = make("reacher")
    yield env
    env.close()


def test_limits_and_dt(reacher):
    low, high = reacher.position_range
    assert np.allclose(low, [-np.deg2rad(160), 0]) and np.allclose(high, [np.deg2rad(160), np.deg2rad(160)])
    assert reacher.dt == 0.1


def test_kinematics_round_trip_and_match_the_simulator(reacher):
    rng = np.random.default_rng(0)
    for _ in range(20):
        theta = np.array([rng.uniform(*SHOULDER_RANGE), rng.uniform(0.05, WRIST_RANGE[1])])
        reacher.set_state(np.concatenate([theta, np.zeros(2)]))
        assert np.allclose(reacher.end_effector(), forward_kinematics(theta), atol=1e-9)
        assert np.allclose(inverse_kinematics(forward_kinematics(theta)), theta, atol=1e-6)


def test_armature_decouples_the_joints(reacher):
    """Each torque drives mostly its own joint and the velocity responds over more than a
    control step (without armature: coupling up to 0.87, time constants 0.006-0.08 s)."""
    import mujoco

    m, d = reacher.model, reacher.data
    for wrist in np.linspace(*WRIST_RANGE, 5):
        d.qpos[:] = [0.3, wrist]
        mujoco.mj_forward(m, d)
        M = np.zeros((2, 2))
        mujoco.mj_fullM(m, d, M)
        Minv = np.linalg.inv(M)
        assert abs(Minv[0, 1]) / np.sqrt(Minv[0, 0] * Minv[1, 1]) < 0.3
        tau = 1 / (m.dof_damping * np.diag(Minv))
        assert np.all(tau > reacher.dt)


def test_balls_are_reachable_within_the_limits():
    for ball in BALL_POSITIONS:
        theta = inverse_kinematics(ball)
        assert SHOULDER_RANGE[0] <= theta[0] <= SHOULDER_RANGE[1] and WRIST_RANGE[0] <= theta[1] <= WRIST_RANGE[1]


def _at(ball: int, speed: float = 0.0) -> np.ndarray:
    return np.concatenate([inverse_kinematics(BALL_POSITIONS[ball]), [speed, 0.0]])


def test_reward_counts_targets_in_order_only():
    assert sequential_reward(np.stack([_at(0), _at(1), _at(2)])) == 3
    assert sequential_reward(np.stack([_at(1), _at(2)])) == 0
    assert sequential_reward(np.stack([_at(0), _at(2), _at(1)])) == 2
    assert sequential_reward(np.stack([_at(0), _at(0), _at(0)])) == 1


def test_reward_thresholds():
    assert sequential_reward(np.stack([_at(0, speed=SPEED_TOLERANCE * 1.1)])) == 0
    assert sequential_reward(np.stack([_at(0, speed=SPEED_TOLERANCE * 0.9)])) == 1
    theta = inverse_kinematics(BALL_POSITIONS[0])
    for offset, expected in ((REACH_TOLERANCE * 0.9, 1), (REACH_TOLERANCE * 1.1, 0)):
        target = BALL_POSITIONS[0] + np.array([offset, 0.0])
        state = np.concatenate([inverse_kinematics(target), [0.0, 0.0]])
        assert np.isclose(np.linalg.norm(forward_kinematics(state[:2]) - BALL_POSITIONS[0]), offset)
        assert sequential_reward(state[None]) == expected, offset
    assert theta.shape == (2,)


def test_demo_start_respects_the_wrist_limit():
    rng = np.random.default_rng(0)
    starts = np.array([demo_start(rng) for _ in range(500)])
    assert starts[:, 0].min() >= 0 and starts[:, 0].max() <= 1
    assert starts[:, 1].max() <= WRIST_RANGE[1] + 1e-12 and starts[:, 1].min() >= np.pi - 0.8 - 1e-12


def test_demonstrations_score_three(reacher):
    ep = record_demonstrations(reacher, 5, 120, seed=4, progress=False)
    assert ep.demonstration.all() and ep.frames.shape == (5, 121, 64, 64, 3)
    assert [sequential_reward(s) for s in ep.states] == [3] * 5


def test_noisy_demonstrations_add_the_stated_noise(reacher):
    clean = record_demonstrations(reacher, 1, 30, seed=5, progress=False)
    noisy = record_demonstrations(reacher, 1, 30, seed=5, noise_std=NOISE_STD, progress=False)
    assert not np.array_equal(clean.actions, noisy.actions)
    assert np.abs(noisy.actions).max() <= 1.0


def test_task_precision_is_the_reward_condition_at_the_goal(reacher):
    goal = np.array([0.3, 1.0])
    at_goal = reacher.task_precision(np.concatenate([goal, [0.0, 0.1]]), goal)
    assert at_goal["end_effector_error"] < 1e-12 and at_goal["reward_condition"]
    moving = reacher.task_precision(np.concatenate([goal, [0.3, 0.0]]), goal)
    assert not moving["reward_condition"] and moving["speed"] == pytest.approx(0.3)
    off = reacher.task_precision(np.concatenate([goal + [0.1, 0.0], [0.0, 0.0]]), goal)
    assert off["end_effector_error"] > REACH_TOLERANCE and not off["reward_condition"]


def test_the_stock_arm_is_the_same_task_with_dm_controls_damping_and_its_own_demonstrator_scores_3():
    from newtonian_vae.envs.reacher import PHYSICS
    from newtonian_vae.imitation.policies import DemonstratorPolicy
    from newtonian_vae.imitation.rollout import evaluate, starts

    stock = make("reacher_stock")
    try:
        assert stock.name == "reacher_stock" and list(stock.model.dof_damping) == [0.01, 0.01]
        assert list(stock.model.dof_armature) == [0.0, 0.0] and PHYSICS["project"]["damping"] == 0.05
        rollouts = evaluate(stock, None, DemonstratorPolicy(stock.demonstrator()), starts(3, 7), 120, 0.0, 1)
        assert [r.reward for r in rollouts] == [3, 3, 3]
        # the project arm's gains do not settle the lighter arm below the speed bound
        assert max(r.reward for r in evaluate(stock, None, DemonstratorPolicy(), starts(3, 7), 120, 0.0, 1)) < 3
    finally:
        stock.close()
