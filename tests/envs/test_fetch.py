import numpy as np
import pytest

from newtonian_vae.envs import make
from newtonian_vae.envs.fetch import ACCEL, WORKSPACE_HIGH


@pytest.fixture(scope="module")
def fetch():
    env = make("fetch")
    yield env
    env.close()


def test_configuration_is_gripper_position_and_opening(fetch):
    c = fetch.center
    goal = np.concatenate([c + np.array([0.1, -0.05, 0.08]), [0.06]])
    fetch.set_state(np.concatenate([goal, np.zeros(4)]))
    assert np.allclose(fetch.position(), goal, atol=2e-3)
    assert fetch.goal_distance(fetch.position(), goal) < 2e-3


def test_actions_accelerate_the_gripper(fetch):
    """From rest, a constant action moves the gripper slowly at first, faster later (u is a force)."""
    fetch.set_state(np.concatenate([fetch.center, [0.05], np.zeros(4)]))
    xs = [fetch.position()[0]]
    for _ in range(4):
        fetch.step(np.array([1.0, 0.0, 0.0, 0.0]))
        xs.append(fetch.position()[0])
    steps = np.diff(xs)
    assert steps[0] > 0 and steps[2] > 1.5 * steps[0]
    assert 0 < fetch.state()[4] <= ACCEL * 0.4  # target speed, integrated from the action


def test_workspace_bounds_the_motion(fetch):
    fetch.set_state(np.concatenate([fetch.center, [0.05], np.zeros(4)]))
    for _ in range(40):
        fetch.step(np.array([0.0, 0.0, 1.0, 1.0]))
    pos = fetch.position()
    assert pos[2] <= fetch.center[2] + WORKSPACE_HIGH[2] + 0.01 and pos[3] <= 0.1 + 1e-9


def test_goal_marker_is_hidden(fetch):
    assert (fetch.model.site_rgba[:, 3] == 0).all()


def test_a_still_gripper_gives_a_still_frame(fetch):
    """The frame depends on the gripper, not on the time since the reset: the stock torso crept up
    2.4 mm a second (its start is below its limit), moving the arm around the welded gripper, and
    40 still steps changed a fifth as many pixels as a 2 cm move does."""
    p = np.concatenate([fetch.center + np.array([0.05, -0.04, 0.03]), [0.05], np.zeros(4)])
    moved = p.copy()
    moved[0] += 0.02
    far = fetch.set_state(moved).astype(int)
    start = fetch.set_state(p).astype(int)
    torso = fetch.model.joint("robot0:torso_lift_joint").qposadr[0]
    height = fetch.data.qpos[torso]
    for _ in range(40):
        still = fetch.step(np.zeros(4)).astype(int)
    assert abs(fetch.data.qpos[torso] - height) < 1e-4
    assert np.allclose(fetch.position(), p[:4], atol=1e-3)
    assert np.abs(still - start).sum() < 0.05 * np.abs(far - start).sum()


def test_the_arms_posture_does_not_depend_on_the_path(fetch):
    """Seven joints hold a 3-D gripper position: driven from low in the workspace to a high corner,
    the stock arm ended with its upper arm rolled 83 degrees from the posture set_state settles
    into there (how goal images are made), and the frame differed by 1.1 times a 2 cm move's pixels
    (held: 2 degrees, 0.3 of them: the view is most sensitive at that corner)."""
    low, goal = fetch.center + np.array([-0.15, 0.15, -0.1]), fetch.center + np.array([-0.13, -0.1, 0.14])
    fetch.set_state(np.concatenate([low, [0.05], np.zeros(4)]))
    for _ in range(60):  # a PD law on the true state: the target's speed is part of it
        s = fetch.state()
        frame = fetch.step(np.clip(np.r_[20 * (goal - s[:3]) - 4 * s[4:7], 0.0], -1, 1)).astype(int)
    roll = fetch.model.joint("robot0:upperarm_roll_joint").qposadr[0]
    angle, at = fetch.data.qpos[roll], fetch.position()
    assert np.linalg.norm(at[:3] - goal) < 0.01
    moved = fetch.set_state(np.concatenate([at - [0.02, 0, 0, 0], np.zeros(4)])).astype(int)
    rest = fetch.set_state(np.concatenate([at, np.zeros(4)])).astype(int)
    assert abs(np.degrees(angle - fetch.data.qpos[roll])) < 5
    assert np.abs(frame - rest).sum() < 0.5 * np.abs(moved - rest).sum()


def test_making_fetch_prints_no_notice_about_other_environments():
    """gymnasium-robotics prints a notice about the Adroit hands at import; a Fetch command did too."""
    import subprocess
    import sys

    code = "from newtonian_vae.envs import make; make('fetch').close()"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Adroit" not in done.stderr
