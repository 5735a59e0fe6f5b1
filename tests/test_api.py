"""The Python API (``newtonian_vae.load_run``): the snippet of docs/api.md runs as written; numpy
uint8 frames in (one, a batch, another size), numpy latents out, as the model encodes them; the
controller acts as the in-package PID of ``nvae control``; ``import newtonian_vae`` loads no PyTorch."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.frames import BAD_FRAMES

DOC = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def doc_snippet(name: str) -> str:
    """The ```python block after ``<!-- snippet: NAME`` in docs/api.md, as written there."""
    text = DOC.read_text()
    assert f"<!-- snippet: {name} " in text, f"docs/api.md has no snippet {name!r}"
    return text.split(f"<!-- snippet: {name} ", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]


def _frames(run):
    from newtonian_vae.data.episodes import load

    return np.asarray(load(run.config.data).frames)


def test_import_newtonian_vae_stays_light_and_load_run_is_the_api():
    code = (
        "import sys, newtonian_vae; light = 'torch' not in sys.modules; from newtonian_vae import api; "
        "print(light, newtonian_vae.load_run is api.load_run, 'load_run' in newtonian_vae.__all__)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "True", "True"]


def test_the_documented_snippet_runs_verbatim(tiny_pm_run, tmp_path, monkeypatch, capsys):
    code = doc_snippet("load-run")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "RUN").symlink_to(tiny_pm_run)
    ns = {"__name__": "docs_api_snippet"}
    exec(compile(code, f"{DOC}:load-run", "exec"), ns)
    ns["env"].close()
    printed = next(line for line in code.splitlines() if line.startswith("print("))
    assert capsys.readouterr().out.strip() == printed.split("# ", 1)[1]  # what the comment says it prints
    assert ns["x"].shape == (2,) and ns["x"].dtype == np.float32 and ns["xs"].shape == (2, 2)
    assert np.abs(ns["xs"][0] - ns["x"]).max() <= 1e-5


def test_encode_takes_numpy_uint8_frames_as_the_model_encodes_them(tiny_pm_run):
    import torch
    from PIL import Image

    import newtonian_vae
    from newtonian_vae.data.importer import to_frame

    run = newtonian_vae.load_run(tiny_pm_run)
    assert run.config.env == "point_mass" and run.config.image_size == 64 and run.latent_dim == 2
    frames = _frames(run)[0]
    with torch.no_grad():
        expected = run.model.encode_mean(torch.from_numpy(frames)).numpy()
    assert np.abs(run.encode(frames) - expected).max() <= 1e-6
    assert np.abs(run.encode(frames[3]) - expected[3]).max() <= 1e-6
    # Another size is resized by area averaging: a frame blown up 2 x 3 (each pixel a block) comes back exact.
    assert np.array_equal(run.encode(frames[3].repeat(2, 0).repeat(3, 1)), run.encode(frames[3]))
    odd = np.random.default_rng(0).integers(0, 256, (90, 75, 3), dtype=np.uint8)
    assert np.array_equal(run.encode(odd), run.encode(to_frame(Image.fromarray(odd), 64)))


@BAD_FRAMES
def test_encode_refuses_a_frame_that_is_not_uint8_rgb_in_one_line(tiny_pm_run, frame, message):
    import newtonian_vae

    run = newtonian_vae.load_run(tiny_pm_run)
    for call in (run.encode, run.controller(goal_latent=np.zeros(2)).act):
        with pytest.raises(ValueError) as e:
            call(frame)
        assert message in str(e.value) and "resized to (64, 64, 3)" in str(e.value)
        assert len(str(e.value).splitlines()) == 1


def test_the_controller_acts_as_the_in_package_pid_of_nvae_control(tiny_pm_run):
    import newtonian_vae
    from newtonian_vae.control.evaluate import OnAxes, encode_frame, latent_half_range
    from newtonian_vae.control.pid import PID, PIDGains
    from newtonian_vae.envs import make

    run = newtonian_vae.load_run(tiny_pm_run)
    env = make("point_mass")
    low, high = env.action_low, env.action_high
    env.close()
    assert all(np.array_equal(a, b) for a, b in zip(run.action_bounds, (low, high), strict=True))
    frames = _frames(run)
    goal, stats = frames[1, -1], run.latent_stats
    for gains, as_given in [
        ((0.05, 0.01, 0.005), (0.05, 0.01, 0.005)),
        ((0.05,), (0.05, 0, 0)),
        ("8", (8, 0, 0)),
        (None, (8, 2, 0.5)),
    ]:
        controller = run.controller(goal, gains=gains)
        assert controller.gains == PIDGains(*as_given)
        pid = OnAxes(
            PID(PIDGains(*as_given), run.config.dt, low, high, scale=latent_half_range(stats)[stats["axes"]]),
            stats["axes"],
            stats["signs"],
        )
        x_goal = encode_frame(run.model, goal)
        for episode in range(2):  # the memory carries along an episode and reset clears it
            actions = np.stack([controller(f) for f in frames[0]])
            reference = np.stack([pid(encode_frame(run.model, f), x_goal) for f in frames[0]])
            assert np.abs(actions - reference).max() <= 1e-9, (gains, episode)
            controller.reset()
            pid.reset()
    with pytest.raises(ValueError, match="give one goal"):
        run.controller()
    with pytest.raises(ValueError, match="acts on one uint8 RGB frame"):
        run.controller(goal).act(frames[0])


def test_load_run_refuses_a_folder_that_is_not_a_run_in_one_line(tmp_path):
    import newtonian_vae
    from newtonian_vae.errors import UserError

    with pytest.raises(UserError, match="not a run directory"):
        newtonian_vae.load_run(tmp_path)
