"""``fetch_stock``: the paper's FetchReach arm (torso free, no roll spring), one name from ``fetch``."""

import numpy as np
import pytest

from newtonian_vae.envs import make
from newtonian_vae.envs.fetch import ROLL_STIFFNESS, _make_stock_env

TORSO, ROLL = "robot0:torso_lift_joint", "robot0:upperarm_roll_joint"


def _joints(model) -> dict:
    torso, roll = model.joint(TORSO), model.joint(ROLL)
    return {
        "torso limited": int(model.jnt_limited[torso.id]),
        "torso damping": float(model.dof_damping[torso.dofadr[0]]),
        "roll stiffness": float(model.jnt_stiffness[roll.id]),
        "roll spring angle": float(model.qpos_spring[roll.qposadr[0]]),
    }


@pytest.fixture(scope="module")
def stock():
    env = make("fetch_stock")
    yield env
    env.close()


def test_the_stock_variant_has_fetchreachs_own_torso_and_roll_joints(stock):
    gym = _make_stock_env()
    try:
        assert _joints(stock.model) == _joints(gym.model)
    finally:
        gym.close()
    project = make("fetch")
    try:
        held = _joints(project.model)
    finally:
        project.close()
    assert held["torso limited"] == 0 and held["roll stiffness"] == ROLL_STIFFNESS
    assert _joints(stock.model)["torso limited"] == 1 and _joints(stock.model)["roll stiffness"] == 0.0
    assert stock.name == "fetch_stock" and stock.revision == 1 and project.revision == 3


def test_the_stock_torso_creeps(stock):
    """What revision 2 removed, present here: a still gripper's torso rises, 2.4 mm a second
    (test_fetch.py's still-frame test holds it within 0.1 mm)."""
    p = np.concatenate([stock.center + np.array([0.05, -0.04, 0.03]), [0.05], np.zeros(4)])
    stock.set_state(p)
    torso = stock.model.joint(TORSO).qposadr[0]
    height = stock.data.qpos[torso]
    for _ in range(40):
        stock.step(np.zeros(4))
    assert stock.data.qpos[torso] - height > 5e-3
    assert np.allclose(stock.position(), p[:4], atol=1e-3)
