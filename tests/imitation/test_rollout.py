import numpy as np
import pytest

from newtonian_vae.data.demos import record_demonstrations
from newtonian_vae.envs import make
from newtonian_vae.envs.gym_reacher import ProprioceptiveReacher
from newtonian_vae.envs.reacher_task import ScriptedReacher, sequential_reward
from newtonian_vae.imitation.policies import DemonstratorPolicy
from newtonian_vae.imitation.rollout import mean_ci95, rollout, starts


@pytest.fixture(scope="module")
def reacher():
    env = make("reacher")
    yield env
    env.close()


def test_state_rollout_replays_the_recorded_demonstration(reacher):
    demo = record_demonstrations(reacher, 1, 100, seed=4, progress=False)
    r = rollout(reacher, None, DemonstratorPolicy(), demo.states[0, 0], 100, 0.0, np.random.default_rng(0))
    # The demonstrations apply their actions as stored (float32): equal to rounding.
    assert np.allclose(r.states, demo.states[0], atol=1e-6) and np.allclose(r.actions, demo.actions[0], atol=1e-6)
    assert r.reward == sequential_reward(r.states) == 3


def test_noisy_rollout_reward_is_the_reward_of_its_states(reacher):
    r = rollout(reacher, None, DemonstratorPolicy(), starts(1, 3)[0], 120, 0.25, np.random.default_rng(5))
    assert r.reward == sequential_reward(r.states)
    assert np.abs(r.actions).max() <= 1.0 and len(r.states) == 121


def test_gym_env_reward_sums_to_the_sequential_reward():
    env = ProprioceptiveReacher(horizon=100)
    obs, _ = env.reset(seed=2)
    policy, states, total = ScriptedReacher(), [obs.astype(float)], 0.0
    from gymnasium.utils.env_checker import check_env

    for _ in range(100):
        obs, reward, terminated, truncated, _ = env.step(policy(env._env.state()))
        states.append(env._env.state())
        total += reward
    assert truncated and not terminated
    assert total == sequential_reward(np.array(states)) == 3
    check_env(ProprioceptiveReacher(horizon=10), skip_render_check=True)
    env.close()


def test_mean_ci95():
    mean, ci = mean_ci95([3] * 100)
    assert mean == 3 and ci == 0
    mean, ci = mean_ci95([0, 3] * 50)
    assert mean == 1.5 and ci == pytest.approx(1.96 * np.std([0, 3] * 50, ddof=1) / 10)
