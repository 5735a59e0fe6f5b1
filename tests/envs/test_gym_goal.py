"""The goal-conditioned Gymnasium form: the GoalEnv protocol, a reward HER can recompute from the
goals alone, and a stable-baselines3 HER run that finishes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from newtonian_vae.envs.gym_pixels import GOAL_IDS


@pytest.mark.parametrize("env_id", sorted(GOAL_IDS))
def test_goal_envs_follow_the_goal_env_protocol(env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=5)
        assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
        assert obs["observation"].shape == (64, 64, 3) and obs["observation"].dtype == np.uint8
        assert obs["achieved_goal"].shape == obs["desired_goal"].shape == (len(env.unwrapped.sim.position_names),)
        assert np.array_equal(env.unwrapped.goal_frame(obs["desired_goal"]), info["goal_frame"])
        sim = env.unwrapped.sim
        for _ in range(3):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert reward == env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            assert info["is_success"] == (info["distance"] < sim.success_threshold)
            assert not terminated and not truncated
    finally:
        env.close()


@pytest.mark.parametrize("env_name", ["point_mass", "reacher"])
@pytest.mark.parametrize("reward_type", ["sparse", "dense"])
def test_compute_reward_is_vectorised_and_is_the_success_rule(env_name, reward_type):
    from newtonian_vae.envs.gym_goal import GoalPixelEnv

    env = GoalPixelEnv(env_name, reward_type=reward_type)
    try:
        rng = np.random.default_rng(0)
        achieved = np.stack([env.sim.sample_position(rng) for _ in range(16)])
        low, high = env.sim.position_range
        desired = achieved + rng.normal(0, 0.05, achieved.shape) * (high - low)  # about half within the threshold
        rewards = env.compute_reward(achieved, desired, [{}] * 16)
        assert rewards.shape == (16,) and rewards.dtype == np.float32
        one_by_one = [env.compute_reward(a, d, {}) for a, d in zip(achieved, desired, strict=True)]
        assert np.array_equal(rewards, np.array(one_by_one, dtype=np.float32))
        distance = env.sim.goal_distance(achieved, desired)
        if reward_type == "sparse":
            assert np.array_equal(rewards == 0, distance < env.sim.success_threshold)
            assert 0 < (rewards == 0).sum() < 16 and set(rewards) <= {0.0, -1.0}
        else:
            assert np.allclose(rewards, -distance)
    finally:
        env.close()


def test_goal_episodes_end_at_the_time_limit_only():
    env = gym.make("NewtonianVAE/PointMassGoal-v0")
    obs, _ = env.reset(seed=1)
    for t in range(1, 51):  # stays on the goal: success, yet the episode goes on to the limit
        env.unwrapped.sim.set_state(np.concatenate([obs["desired_goal"], np.zeros(2)]))
        obs, reward, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert info["is_success"] and reward == 0.0 and not terminated
        assert truncated == (t == 50)
    env.close()


@pytest.mark.slow
def test_sb3_her_sac_runs_on_the_point_mass_goal_env():
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny batches: a second thread only waits for the first
    try:
        _her_smoke_run()
    finally:
        torch.set_num_threads(threads)


def _her_smoke_run():
    from stable_baselines3 import SAC, HerReplayBuffer

    env = gym.make("NewtonianVAE/PointMassGoal-v0")
    model = SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        buffer_size=1_000,
        learning_starts=100,  # two finished episodes: HER samples from finished ones only
        batch_size=16,
        policy_kwargs={"net_arch": [16, 16], "features_extractor_kwargs": {"cnn_output_dim": 16}},
        device="cpu",
        seed=0,
    )
    model.learn(total_timesteps=150)  # 50 gradient steps: ~5 s of one idle core
    assert model.num_timesteps == 150
    # Relabelled rewards follow the success rule on the goals they were relabelled to.
    batch = model.replay_buffer.sample(256)
    achieved = batch.next_observations["achieved_goal"].numpy()
    desired = batch.observations["desired_goal"].numpy()
    success = np.linalg.norm(achieved - desired, axis=-1) < env.unwrapped.sim.success_threshold
    rewards = batch.rewards.numpy().ravel()
    assert np.array_equal(rewards == 0, success) and success.any()
    env.close()
