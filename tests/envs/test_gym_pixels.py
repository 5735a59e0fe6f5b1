"""The Gymnasium-facing environments: registered ids, the env checker, and a latent PID policy
from an exported run in a plain Gymnasium loop."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import newtonian_vae.envs.gym_pixels  # noqa: F401  (registers the ids)
from newtonian_vae.cli import main


@pytest.mark.parametrize("env_id", ["NewtonianVAE/PointMass-v0", "NewtonianVAE/Reacher-v0", "NewtonianVAE/Fetch-v0"])
def test_registered_pixel_envs_pass_the_gymnasium_checker(env_id):
    env = gym.make(env_id)
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=3)
        assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8 and info["goal_frame"].shape == (64, 64, 3)
        again, _ = env.reset(seed=3)
        assert np.array_equal(obs, again)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward == -info["distance"] and not truncated
    finally:
        env.close()


def test_a_latent_pid_policy_drives_the_gymnasium_point_mass(tmp_path, tiny_pm_run):
    from newtonian_vae.export.runtime import LatentPIDPolicy

    assert main(["export", str(tiny_pm_run), "--out", str(tmp_path / "policy")]) == 0
    env = gym.make("NewtonianVAE/PointMass-v0")
    obs, info = env.reset(seed=0)
    policy = LatentPIDPolicy(tmp_path / "policy", goal_frame=info["goal_frame"])
    steps = 0
    for _ in range(60):
        u = policy(obs)
        assert env.action_space.contains(u.astype(np.float32))
        obs, reward, terminated, truncated, info = env.step(u)
        steps += 1
        if terminated or truncated:
            break
    assert (terminated or truncated) and steps <= 50  # the registered time limit ends it
    env.close()
