"""The Gymnasium-facing environments: registered ids, the env checker, and a latent PID policy
from an exported run in a plain Gymnasium loop."""

import subprocess
import sys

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


def test_gym_make_finds_the_ids_without_a_project_import_and_exits_quietly():
    # A fresh process that imports gymnasium only: the id's module prefix makes gym.make import the
    # registering module. One env is left open: its renderer must still be torn down quietly.
    code = """
import sys
import gymnasium as gym
assert "newtonian_vae" not in sys.modules
closed = gym.make("newtonian_vae.envs.gym_pixels:NewtonianVAE/PointMass-v0")
closed.reset(seed=0)
closed.close()
left_open = gym.make("NewtonianVAE/PointMassGoal-v0")
obs, info = left_open.reset(seed=0)
obs, *_ = left_open.step(left_open.action_space.sample())
print(obs["observation"].shape, "is_success" in info)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["(64,", "64,", "3)", "True"]
    assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr, done.stderr


@pytest.mark.slow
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
