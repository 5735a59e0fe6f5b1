"""``nvae export``: the exported policy acts as the PyTorch policy does on the run's recorded
frames; a TorchScript policy loads only when trusted; an existing export is swapped, never
half-replaced; folders the tool did not write and bad flags are refused before anything is written.
An export prints no warning, keeps the umask and writes one ONNX file that carries its metadata; the
runtime resizes a frame of another size, refuses one that is not uint8 RGB, and is called as a
stable-baselines3 policy (``predict``, the snippet of docs/api.md)."""

import json
import logging
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from newtonian_vae.cli import main
from tests.frames import BAD_FRAMES

#: Actions of the exported policy and of the in-package PID on PyTorch's latents may differ by
#: this much: the encoders agree to 1e-5 in ``x``, which the PID scales by ``K / h`` (``h`` the
#: latent's half-range) before the bounds clip it.
ACTION_TOLERANCE = 1e-4
#: Small gains, so that the actions stay inside the bounds and the comparison is not only of clipping.
GAINS = (0.05, 0.01, 0.005)


def nvae(*args) -> int:
    return main([str(a) for a in args])


def _tree(root):
    """Every file under ``root`` with its bytes (folders as ``None``): what a refused command must not change."""
    return {str(p.relative_to(root)): p.read_bytes() if p.is_file() else None for p in sorted(root.rglob("*"))}


def _pytorch_actions(run, frames, goal, gains=GAINS):
    """The in-package PID on PyTorch's posterior means of ``frames`` (a sequence, so the integral and
    derivative terms act too), with the environment's action bounds."""
    from newtonian_vae.control.evaluate import OnAxes, encode_frame, latent_half_range
    from newtonian_vae.control.pid import PID, PIDGains
    from newtonian_vae.envs import make
    from newtonian_vae.train.run_files import load_model

    model, cfg, state = load_model(run)
    env = make(cfg.env)
    low, high = env.action_low, env.action_high
    env.close()
    stats = state["latent_stats"]
    pid = OnAxes(
        PID(PIDGains(*gains), cfg.dt, low, high, scale=latent_half_range(stats)[stats["axes"]]),
        stats["axes"],
        stats["signs"],
    )
    x_goal = encode_frame(model, goal)
    return np.stack([pid(encode_frame(model, f), x_goal) for f in frames]), low, high


def _recorded_frames(run):
    from newtonian_vae.data.episodes import load
    from newtonian_vae.train.config import load_run_config

    return load(load_run_config(run).data).frames


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
@pytest.mark.slow
def test_exported_policy_acts_as_the_pytorch_policy_on_recorded_frames(tiny_pm_run, tmp_path, fmt):
    from newtonian_vae.export.runtime import Encoder, LatentPIDPolicy
    from newtonian_vae.train.config import load_run_config
    from newtonian_vae.train.run_files import load_model

    out = tmp_path / "policy"
    gains = ",".join(map(str, GAINS))
    assert (
        nvae("export", tiny_pm_run, "--out", out, "--format", fmt, "--gains", gains, "--json", tmp_path / "x.json") == 0
    )
    check = json.loads((tmp_path / "x.json").read_text())
    assert check["format"] == fmt and check["frames_from"] == load_run_config(tiny_pm_run).data
    trusted = fmt == "torchscript"
    recorded = _recorded_frames(tiny_pm_run)
    # The encoder on every recorded frame, not only the 16 export checked.
    model, _, _ = load_model(tiny_pm_run)
    import torch

    frames = recorded.reshape(-1, *recorded.shape[2:])
    with torch.no_grad():
        expected = model.encode_mean(torch.from_numpy(frames)).numpy()
    assert np.abs(Encoder(out, allow_torchscript=trusted)(frames) - expected).max() <= 1e-5
    # The policy, frame by frame along each recorded episode, towards the last frame of another.
    for e in range(len(recorded)):
        goal = recorded[(e + 1) % len(recorded), -1]
        policy = LatentPIDPolicy(out, goal_frame=goal, allow_torchscript=trusted)
        actions = np.stack([policy(f) for f in recorded[e]])
        reference, low, high = _pytorch_actions(tiny_pm_run, recorded[e], goal)
        assert np.abs(actions - reference).max() <= ACTION_TOLERANCE
        assert ((actions > low) & (actions < high)).mean() > 0.5  # mostly inside the bounds: not only clipping
    # The check has teeth: the same comparison on a policy.json with its signs flipped fails.
    tampered = tmp_path / "tampered"
    shutil.copytree(out, tampered)
    meta = json.loads((tampered / "policy.json").read_text())
    (tampered / "policy.json").write_text(json.dumps({**meta, "signs": [-s for s in meta["signs"]]}))
    goal = recorded[1, -1]
    policy = LatentPIDPolicy(tampered, goal_frame=goal, allow_torchscript=trusted)
    assert (
        np.abs(np.stack([policy(f) for f in recorded[0]]) - _pytorch_actions(tiny_pm_run, recorded[0], goal)[0]).max()
        > 1e-3
    )


def test_a_torchscript_policy_loads_only_when_trusted(tiny_pm_run, tmp_path):
    from newtonian_vae.export.runtime import Encoder, LatentPIDPolicy

    out = tmp_path / "policy"
    assert nvae("export", tiny_pm_run, "--out", out, "--format", "torchscript") == 0
    goal = _recorded_frames(tiny_pm_run)[0, 0]
    for load in (lambda: Encoder(out), lambda: LatentPIDPolicy(out, goal_frame=goal)):
        with pytest.raises(ValueError, match="runs code from its file when loaded.*trusted source"):
            load()
    assert LatentPIDPolicy(out, goal_frame=goal, allow_torchscript=True)(goal).shape == (2,)


def test_exporting_again_swaps_the_new_policy_in_and_leaves_nothing_beside_it(tiny_pm_run, tmp_path):
    out = tmp_path / "policies" / "policy"
    assert nvae("export", tiny_pm_run, "--out", out, "--format", "torchscript", "--gains", "1") == 0
    assert nvae("export", tiny_pm_run, "--out", out, "--gains", "2,0,0") == 0
    meta = json.loads((out / "policy.json").read_text())
    assert meta["format"] == "onnx" and meta["gains"] == {"K_p": 2.0, "K_i": 0.0, "K_d": 0.0}
    assert {p.name for p in out.iterdir()} == {"policy.json", "encoder.onnx"}
    assert [p.name for p in (tmp_path / "policies").iterdir()] == ["policy"]  # no temporary or old folder left


def test_a_failed_rename_puts_the_old_policy_back(tmp_path, monkeypatch):
    import os

    from newtonian_vae.export import write

    old, new = tmp_path / "policy", tmp_path / ".policy.new.abc"
    old.mkdir()
    new.mkdir()
    (old / "policy.json").write_text("old")
    (new / "policy.json").write_text("new")
    calls = []

    def rename(a, b):
        calls.append((a, b))
        if len(calls) == 2:  # the new folder's rename into place
            raise OSError(28, "No space left on device")
        os.replace(a, b)

    monkeypatch.setattr(write.os, "rename", rename)
    with pytest.raises(OSError):
        write._swap_in(new, old)
    assert (old / "policy.json").read_text() == "old" and (new / "policy.json").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".policy.new.abc", "policy"]


def test_a_failed_check_leaves_the_old_policy_untouched(tiny_pm_run, tmp_path, monkeypatch, capsys):
    from newtonian_vae.export import runtime

    out = tmp_path / "policy"
    assert nvae("export", tiny_pm_run, "--out", out, "--format", "torchscript") == 0
    before = _tree(tmp_path)
    call = runtime.Encoder.__call__
    monkeypatch.setattr(runtime.Encoder, "__call__", lambda self, frames: call(self, frames) + 1e-3)
    capsys.readouterr()
    assert nvae("export", tiny_pm_run, "--out", out, "--format", "torchscript") == 2
    err = capsys.readouterr().err.strip()
    assert "differs from PyTorch by 1.00e-03" in err and len(err.splitlines()) == 1
    assert _tree(tmp_path) == before


def _place(root, what):
    """Something at ``root / "out"`` that export must refuse to replace (or ``None``: nothing there)."""
    out = root / "out"
    if what == "a user's folder":
        out.mkdir()
        (out / "keep.txt").write_text("mine")
    elif what == "a policy.json without the tool's marker":
        out.mkdir()
        (out / "policy.json").write_text(json.dumps({"version": 1, "format": "onnx"}))
        (out / "encoder.onnx").write_bytes(b"someone else's")
    elif what == "unreadable policy.json":
        out.mkdir()
        (out / "policy.json").write_text("{")
    elif what == "an export with another file in it":
        out.mkdir()
        (out / "policy.json").write_text(json.dumps({"kind": "newtonian_vae.policy", "format": "onnx"}))
        (out / "encoder.onnx").write_bytes(b"x")
        (out / "notes.txt").write_text("my notes")
    elif what == "an export without its encoder":
        out.mkdir()
        (out / "policy.json").write_text(json.dumps({"kind": "newtonian_vae.policy", "format": "onnx"}))
    elif what == "a file":
        out.write_text("a file")
    elif what == "inside a file":
        (root / "afile").write_text("a file")
        return root / "afile" / "out"
    elif what == "a symbolic link":
        (root / "target").mkdir()
        out.symlink_to(root / "target")
    elif what == "a folder":
        (root / "a_folder").mkdir()
    return out


@pytest.mark.parametrize(
    "what, flags, message",
    [
        ("a user's folder", [], "exists and is not an exported policy folder"),
        ("a policy.json without the tool's marker", [], "exists and is not an exported policy folder"),
        ("unreadable policy.json", [], "exists and is not an exported policy folder"),
        ("an export with another file in it", [], "also holds notes.txt, so it is not a complete exported policy"),
        ("an export without its encoder", [], "lacks encoder.onnx, so it is not a complete exported policy"),
        ("a file", [], "is a file; give a folder"),
        ("inside a file", [], "afile is a file, so nothing can be written under it"),
        ("a symbolic link", [], "is a symbolic link"),
        (None, ["--benchmark", "--seconds", "0"], "--seconds must be a positive number"),
        (None, ["--benchmark", "--seconds", "inf"], "--seconds must be a positive number"),
        (None, ["--benchmark", "--seconds", "nan"], "--seconds must be a positive number"),
        (None, ["--gains", "1,x"], "--gains must be K_p[,K_i,K_d] numbers"),
        (None, ["--gains", "1,2,3,4"], "--gains must be K_p[,K_i,K_d] numbers"),
        ("a folder", ["--json", "{root}/a_folder"], "is a folder; give a file"),
        (None, ["--json", "{root}/out/check.json"], "inside --out"),
    ],
    ids=lambda v: (" ".join(v) or "-") if isinstance(v, list) else None,
)
def test_export_refuses_what_it_did_not_write_and_bad_flags_before_writing(
    tiny_pm_run, tmp_path, capsys, what, flags, message
):
    out = _place(tmp_path, what)
    before = _tree(tmp_path)
    assert nvae("export", tiny_pm_run, "--out", out, *(f.format(root=tmp_path) for f in flags)) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert _tree(tmp_path) == before


@pytest.mark.slow
def test_export_refuses_a_run_whose_data_is_gone(tmp_path, capsys, tiny_episodes):
    data, run = tmp_path / "data", tmp_path / "run"
    tiny_episodes.save(data / "episodes.npz")
    assert nvae("train", data, "--out", run, "--epochs", 1, "--batch-size", 4, "--window", 5, "--no-progress") == 0
    shutil.rmtree(data)
    capsys.readouterr()
    assert nvae("export", run, "--out", tmp_path / "policy") == 2
    err = capsys.readouterr().err.strip()
    assert "no such data file" in err and "export checks the encoder on its recorded frames" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "policy").exists()


DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"


def doc_snippet(name: str) -> str:
    """The ```python block after ``<!-- snippet: NAME`` in docs/api.md, as written there."""
    text = DOC.read_text()
    assert f"<!-- snippet: {name} " in text, f"docs/api.md has no snippet {name!r}"
    return text.split(f"<!-- snippet: {name} ", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]


@pytest.fixture(scope="module")
def policy_dir(tiny_pm_run, tmp_path_factory):
    """An ONNX export of the tiny run with small gains (actions mostly inside the bounds)."""
    out = tmp_path_factory.mktemp("export") / "policy"
    assert nvae("export", tiny_pm_run, "--out", out, "--gains", ",".join(map(str, GAINS))) == 0
    return out


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
@pytest.mark.slow
def test_an_export_prints_no_warning_keeps_the_umask_and_its_onnx_file_carries_the_metadata(
    tiny_pm_run, tmp_path, recwarn, capfd, fmt
):
    import onnx

    from newtonian_vae.envs import make
    from newtonian_vae.provenance import package_version

    class Records(logging.Handler):
        def emit(self, record):
            logged.append(record.getMessage())

    out, logged, handler = tmp_path / "policy", [], Records(logging.WARNING)
    capfd.readouterr()
    recwarn.clear()
    umask = os.umask(0o027)
    # torch's loggers write to the stderr of when torch was imported, which capfd does not see; and
    # torch.onnx does not propagate to torch
    loggers = [logging.getLogger(name) for name in ("torch", "torch.onnx")]
    for logger in loggers:
        logger.addHandler(handler)
    try:
        assert nvae("export", tiny_pm_run, "--out", out, "--format", fmt) == 0
    finally:
        for logger in loggers:
            logger.removeHandler(handler)
        os.umask(umask)
    captured = capfd.readouterr()
    assert [str(w.message) for w in recwarn] == [] and logged == [] and captured.err == "", captured.err
    assert captured.out.startswith(f"wrote {out}") and len(captured.out.splitlines()) == 1
    assert out.stat().st_mode & 0o777 == 0o750  # 0o777 less the umask, not mkdtemp's 0o700
    assert all(p.stat().st_mode & 0o777 == 0o640 for p in out.iterdir())
    if fmt != "onnx":
        return
    assert sorted(p.name for p in out.iterdir()) == ["encoder.onnx", "policy.json"]  # one self-contained file
    props = {p.key: p.value for p in onnx.load(str(out / "encoder.onnx")).metadata_props}
    meta = json.loads((out / "policy.json").read_text())
    env = make("point_mass")
    low, high = env.action_low.tolist(), env.action_high.tolist()
    env.close()
    assert props["newtonian_vae.version"] == package_version()
    assert props["newtonian_vae.code_version"] == meta["code_version"]["version"] != ""
    assert props["policy_format_version"] == "1" and props["image_size"] == "64"
    assert props["input"] == "uint8 RGB frames (N, 64, 64, 3), values 0-255" == meta["input"]
    assert "/ 255" in props["preprocessing"] and "Resampling.BOX" in props["preprocessing"]
    assert json.loads(props["action_low"]) == low == meta["action_low"]
    assert json.loads(props["action_high"]) == high == meta["action_high"]
    assert props["action_bounds_from"] == "environment" and json.loads(props["dt"]) == meta["dt"]
    controller = json.loads(props["controller"])
    assert controller["gains"] == meta["gains"] and controller["axes"] == meta["axes"]


def test_the_policy_resizes_a_frame_of_another_size_by_area_averaging(tiny_pm_run, policy_dir):
    from PIL import Image

    from newtonian_vae.data.importer import to_frame
    from newtonian_vae.export.runtime import Encoder, LatentPIDPolicy

    frames = _recorded_frames(tiny_pm_run)[0]
    encoder = Encoder(policy_dir)
    # Each pixel blown up to a 2 x 3 block: area averaging gives the frame back exactly.
    big = frames.repeat(2, 1).repeat(3, 2)
    assert big.shape[1:] == (128, 192, 3) and np.array_equal(encoder(big), encoder(frames))
    odd = np.random.default_rng(0).integers(0, 256, (90, 75, 3), dtype=np.uint8)
    assert np.array_equal(encoder(odd), encoder(to_frame(Image.fromarray(odd), 64)))  # the importer's resize
    a, b = LatentPIDPolicy(policy_dir, goal_frame=frames[-1]), LatentPIDPolicy(policy_dir, goal_frame=big[-1])
    assert np.array_equal(np.stack([a(f) for f in frames]), np.stack([b(f) for f in big]))


@BAD_FRAMES
def test_the_policy_refuses_a_frame_that_is_not_uint8_rgb_in_one_line(policy_dir, frame, message):
    from newtonian_vae.export.runtime import Encoder, LatentPIDPolicy

    policy = LatentPIDPolicy(policy_dir, goal_latent=np.zeros(2))
    for call in (policy, policy.predict, Encoder(policy_dir), lambda f: LatentPIDPolicy(policy_dir, goal_frame=f)):
        with pytest.raises(ValueError) as e:
            call(frame)
        assert message in str(e.value) and "resized to (64, 64, 3)" in str(e.value)
        assert len(str(e.value).splitlines()) == 1


def test_predict_is_the_policy_called_as_a_stable_baselines3_policy(tiny_pm_run, policy_dir):
    from newtonian_vae.export.runtime import LatentPIDPolicy

    recorded = _recorded_frames(tiny_pm_run)
    goal, e0, e1 = recorded[2, -1], recorded[0], recorded[1]

    def policy():
        return LatentPIDPolicy(policy_dir, goal_frame=goal)

    one = policy()
    called = np.stack([one(f) for f in e0])
    # One frame: (action (du,), state); dropping the state continues from the policy's memory.
    p = policy()
    got = [p.predict(f, deterministic=True) for f in e0]
    assert all(a.shape == (2,) and s[0].shape == s[1].shape == (1, 2) for a, s in got)
    assert np.abs(np.stack([a for a, _ in got]) - called).max() <= 1e-9
    # A vector environment's batch: one memory per environment, as two policies on their own.
    p, state, actions = policy(), None, []
    for t in range(len(e0)):
        action, state = p.predict(np.stack([e0[t], e1[t]]), state, episode_start=np.array([t == 0, t == 0]))
        actions.append(action)
    two = policy()
    alone = np.stack([two(f) for f in e1])
    # (a batch of two and one frame may differ in the encoder's last bits)
    assert np.abs(np.stack(actions)[:, 0] - called).max() <= ACTION_TOLERANCE
    assert np.abs(np.stack(actions)[:, 1] - alone).max() <= ACTION_TOLERANCE
    # episode_start clears the memory of the environments that start again; a passed state is resumed.
    p = policy()
    _, state = p.predict(np.stack([e0[0], e1[0]]))
    action, _ = p.predict(np.stack([e0[0], e1[1]]), state, episode_start=np.array([True, False]))
    assert np.abs(action[0] - called[0]).max() <= ACTION_TOLERANCE
    assert np.abs(action[1] - alone[1]).max() <= ACTION_TOLERANCE
    p.reset()
    assert np.abs(p.predict(e0[1], (state[0][:1], state[1][:1]))[0] - called[1]).max() <= ACTION_TOLERANCE
    with pytest.raises(ValueError, match=r"state of shapes \(2, 2\), \(2, 2\): expected two \(1, 2\) arrays"):
        p.predict(e0[1], state)
    # stable-baselines3's own evaluation loop takes it as a policy.
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy

    import newtonian_vae.envs.gym_pixels  # noqa: F401

    env = gym.make("NewtonianVAE/PointMass-v0")
    returns, lengths = evaluate_policy(policy(), env, n_eval_episodes=2, warn=False, return_episode_rewards=True)
    assert len(returns) == 2 and all(0 < n <= 50 for n in lengths) and all(np.isfinite(returns))
    env.close()


def test_the_documented_sb3_snippet_runs_verbatim(policy_dir, tmp_path, monkeypatch):
    code = doc_snippet("sb3-predict")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "POLICY").symlink_to(policy_dir)
    ns = {"__name__": "docs_api_snippet"}
    exec(compile(code, f"{DOC}:sb3-predict", "exec"), ns)
    ns["env"].close()
    assert ns["action"].shape == (2,) and ns["state"][0].shape == (1, 2)
    assert np.isfinite(ns["mean_return"]) and ns["mean_return"] < 0  # rewards are minus the distance to the goal
