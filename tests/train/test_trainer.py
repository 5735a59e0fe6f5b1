import json

import numpy as np
import pytest
import torch

from newtonian_vae.models.newtonian import NewtonianConfig
from newtonian_vae.train import starts as decisions
from newtonian_vae.train.config import RunConfig, TrainConfig
from newtonian_vae.train.run_files import load_model
from newtonian_vae.train.schedule import kl_weight
from newtonian_vae.train.state import attempt_seed
from newtonian_vae.train.trainer import train
from newtonian_vae.train.windows import WindowSampler


def _cfg(episodes, epochs, seed=0, **newtonian):
    return RunConfig(
        data="tiny",
        env=episodes.env,
        dt=episodes.dt,
        action_dim=2,
        image_size=64,
        newtonian=NewtonianConfig(channels=8, dt=episodes.dt, **newtonian),
        train=TrainConfig(epochs=epochs, batch_size=4, window=5, kl_start=0.5, kl_end=1.5, seed=seed),
    )


def test_kl_schedule_holds_then_ramps():
    assert kl_weight(0, 30, 60) == 0.001 and kl_weight(30, 30, 60) == 0.001
    assert kl_weight(45, 30, 60) == pytest.approx(0.5005)
    assert kl_weight(61, 30, 60) == 1.0


def test_windows_are_aligned_slices(tiny_episodes):
    sampler = WindowSampler(tiny_episodes, 5, 4)
    frames = torch.from_numpy(tiny_episodes.frames)
    actions = torch.from_numpy(tiny_episodes.actions)
    batches = list(sampler.epoch(np.random.default_rng(0)))
    assert len(batches) == sampler.batches_per_epoch()
    for b in batches:
        assert b.frames.shape == (4, 5, 64, 64, 3) and b.actions.shape == (4, 4, 2)
        for w in range(4):
            hits = [
                (n, t)
                for n in range(frames.shape[0])
                for t in range(frames.shape[1] - 4)
                if torch.equal(frames[n, t : t + 5], b.frames[w])
            ]
            (n, t), *_ = hits
            assert torch.equal(actions[n, t : t + 4], b.actions[w])


@pytest.mark.slow
@pytest.mark.parametrize(
    "newtonian",
    [
        {},
        {"transition_warmup": 2},
        {"transition_warmup": 2, "transition_std": 0.03},
    ],
    ids=["unit", "warmup", "reacher-sigma"],
)
def test_resumed_run_equals_uninterrupted_run(tmp_path, tiny_episodes, newtonian):
    straight, split = tmp_path / "straight", tmp_path / "split"
    straight.mkdir(), split.mkdir()
    train(straight, tiny_episodes, _cfg(tiny_episodes, 3, **newtonian), progress=False)
    train(split, tiny_episodes, _cfg(tiny_episodes, 1, **newtonian), progress=False)
    train(split, tiny_episodes, _cfg(tiny_episodes, 3, **newtonian), progress=False)
    a = torch.load(straight / "checkpoint.pt", weights_only=True)
    b = torch.load(split / "checkpoint.pt", weights_only=True)
    assert a["epoch"] == b["epoch"] == 3
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    rows = [json.loads(line) for line in (split / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2, 3]
    assert all(0.0 <= r["folded"] <= 1.0 for r in rows)  # the fold share over the training states
    assert all(-1.0 <= r[f"corr_{i}"] <= 1.0 for r in rows for i in (0, 1))


@pytest.mark.slow
def test_resumed_run_takes_the_learning_rate_of_its_config(tmp_path, tiny_episodes):
    run = tmp_path / "run"
    run.mkdir()
    train(run, tiny_episodes, _cfg(tiny_episodes, 1), progress=False)
    cfg = _cfg(tiny_episodes, 2)
    cfg.train.lr = 5e-5  # e.g. a fine-tuning phase set in the run's config.json
    train(run, tiny_episodes, cfg, progress=False)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    assert [g["lr"] for g in state["optimizer"]["param_groups"]] == [5e-5]


@pytest.mark.slow
def test_run_seconds_count_every_session_of_a_resumed_run(tmp_path, tiny_episodes):
    run = tmp_path / "run"
    run.mkdir()
    _, first = train(run, tiny_episodes, _cfg(tiny_episodes, 2), progress=False)
    _, again = train(run, tiny_episodes, _cfg(tiny_episodes, 2), progress=False)  # nothing left to train
    assert first["run_seconds"] > 0
    assert again["run_seconds"] == pytest.approx(first["run_seconds"]) and again["seconds"] < first["seconds"]


@pytest.mark.slow
def test_checkpoint_holds_model_optimizer_config_and_latent_range(tmp_path, tiny_episodes):
    run = tmp_path / "run"
    run.mkdir()
    train(run, tiny_episodes, _cfg(tiny_episodes, 1), progress=False)
    model, cfg, state = load_model(run)
    assert set(state) >= {"model", "optimizer", "epoch", "config", "latent_stats"}
    assert cfg.train.epochs == 1 and cfg.dt == 0.5
    stats = state["latent_stats"]
    assert all(lo < hi for lo, hi in zip(stats["low"], stats["high"], strict=True))
    assert json.loads((run / "config.json").read_text())["kind"] == "newtonian_vae.run"
    assert (run / "tensorboard").is_dir()


class _Payload:
    """Pickled, it would call ``os.system`` when loaded."""

    def __reduce__(self):
        import os

        return (os.system, ("echo pwned > /dev/null",))


@pytest.mark.slow
def test_a_checkpoint_carrying_a_pickled_payload_is_refused_in_one_line(tmp_path, tiny_episodes, capsys):
    from newtonian_vae.cli import main
    from newtonian_vae.errors import UserError

    run = tmp_path / "run"
    run.mkdir()
    train(run, tiny_episodes, _cfg(tiny_episodes, 1), progress=False)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    state["latent_stats"]["extra"] = _Payload()
    torch.save(state, run / "checkpoint.pt")
    with pytest.raises(UserError, match="refused: holds objects other than tensors and plain data"):
        load_model(run)
    assert main(["control", str(run), "--episodes", "1", "--steps", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "refused" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    "content, says",
    [
        (b"epoch 1 loss 3.2\n", "not a PyTorch checkpoint (a text file"),
        (b"", "not a PyTorch checkpoint (an empty file"),
        (b"\x93NUMPY\x01\x00", "not a PyTorch checkpoint (a NumPy .npy array"),
        (b"\x00\xff\x10binary", "not a PyTorch checkpoint (a binary file of another kind"),
        ("half", "unreadable checkpoint, damaged or cut short"),
    ],
)
def test_a_file_that_is_not_a_checkpoint_is_named_for_what_it_is(tmp_path, content, says):
    """Not "could run code" with torch's message cut mid-word: one line saying what the file is."""
    from newtonian_vae.errors import UserError
    from newtonian_vae.train.run_files import read_checkpoint

    path = tmp_path / "checkpoint.pt"
    if content == "half":
        torch.save({"w": torch.zeros(64)}, path)
        path.write_bytes(path.read_bytes()[:200])
    else:
        path.write_bytes(content)
    with pytest.raises(UserError) as e:
        read_checkpoint(path)
    assert says in str(e.value) and "could run code" not in str(e.value) and "\n" not in str(e.value)


def test_latent_stats_correlates_each_controlled_axis_with_its_coordinate():
    from newtonian_vae.eval.true_state import latent_stats

    rng = np.random.default_rng(0)
    positions = rng.uniform(-1, 1, (500, 2))

    class Known:  # axis 0 = -3 * p0, axis 1 = p1 plus noise of its own size
        designated_position, latent_dim = True, 2

        def encode_mean(self, frames):
            p = positions[frames.numpy()]
            return torch.tensor(np.stack([-3 * p[:, 0], p[:, 1] + rng.uniform(-1, 1, len(p))], 1), dtype=torch.float32)

    stats = latent_stats(Known(), torch.arange(500), positions)
    assert stats["corr"][0] == pytest.approx(-1.0)
    assert stats["corr"][1] == pytest.approx(np.sqrt(0.5), abs=0.08)  # equal variances: 1 / sqrt(2)
    assert 0.0 <= stats["folded"] <= 1.0


def test_train_config_rejects_bad_values():
    from newtonian_vae.errors import UserError

    with pytest.raises(UserError, match="--epochs"):
        TrainConfig(epochs=0)
    with pytest.raises(UserError, match="--kl-end"):
        TrainConfig(kl_start=5, kl_end=1)
    with pytest.raises(UserError, match="--device"):
        TrainConfig(device="tpu")


@pytest.mark.slow
def test_resume_drops_metric_rows_past_the_checkpoint(tmp_path, tiny_episodes):
    run = tmp_path / "run"
    run.mkdir()
    train(run, tiny_episodes, _cfg(tiny_episodes, 1), progress=False)
    with open(run / "metrics.jsonl", "a") as f:  # epoch 2 logged, then killed before its checkpoint
        f.write(json.dumps({"epoch": 2, "loss": 123.0}) + "\n")
    train(run, tiny_episodes, _cfg(tiny_episodes, 2), progress=False)
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2] and rows[1]["loss"] != 123.0


@pytest.mark.slow
def test_a_failed_early_check_restarts_as_the_run_of_the_next_attempt_seed(tmp_path, tiny_episodes, monkeypatch):
    """Attempt 1 of seed 0 is exactly the run of seed 10000; the failed attempt's epochs stay on record."""
    from dataclasses import replace

    from newtonian_vae.train import trainer

    calls = []

    def fail_first(row, flips=True, dt=None, weak_ratio=None):
        calls.append(row["attempt"])
        return ["forced failure"] if row["attempt"] == 0 else []

    monkeypatch.setattr(decisions, "early_failures", fail_first)
    cfg = _cfg(tiny_episodes, 2)
    cfg = replace(cfg, train=replace(cfg.train, restarts=2, restart_epoch=1))
    run, ref = tmp_path / "run", tmp_path / "ref"
    run.mkdir(), ref.mkdir()
    _, summary = train(run, tiny_episodes, cfg, progress=False)
    assert calls == [0, 1]  # checked once per attempt, after epoch 1
    assert summary["restarts"] == [{"seed": 0, "epoch": 1, "reasons": ["forced failure"], "start": 0}]
    monkeypatch.setattr(decisions, "early_failures", lambda row, flips=True, dt=None, weak_ratio=None: [])
    train(ref, tiny_episodes, _cfg(tiny_episodes, 2, seed=attempt_seed(0, 1)), progress=False)
    a = torch.load(run / "checkpoint.pt", weights_only=True)
    b = torch.load(ref / "checkpoint.pt", weights_only=True)
    assert a["attempt"] == 1 and a["epoch"] == 2
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    failed = [json.loads(line) for line in (run / "metrics_attempt0.jsonl").read_text().splitlines()]
    kept = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in failed] == [1] and [r["epoch"] for r in kept] == [1, 2]
    assert trainer.run_train_seconds(run) == pytest.approx(sum(r["seconds"] for r in failed + kept))
    train(run, tiny_episodes, cfg, progress=False)  # resuming the finished run changes nothing
    assert torch.load(run / "checkpoint.pt", weights_only=True)["restarts"] == a["restarts"]


@pytest.mark.slow
def test_several_starts_continue_the_one_with_the_largest_recon_gain(tmp_path, tiny_episodes, monkeypatch):
    """Start 1 of 3 wins at the selection epoch: the run is exactly the run of its seed, the others'
    epochs stay on record, no start checkpoint is left and an interrupted run resumes to the same."""
    from dataclasses import replace

    from newtonian_vae.train import trainer

    gains = iter([1.0, 5.0, 2.0] + [0.0] * 10)
    monkeypatch.setattr(trainer, "recon_gain", lambda model, frames: next(gains))
    cfg = _cfg(tiny_episodes, 2)
    cfg = replace(cfg, train=replace(cfg.train, starts=3, select_epoch=1))
    run, ref = tmp_path / "run", tmp_path / "ref"
    run.mkdir(), ref.mkdir()
    _, summary = train(run, tiny_episodes, cfg, progress=False)
    assert [c["seed"] for c in summary["starts"]] == [0, 1_000_000, 2_000_000] and summary["selected"] == 1
    train(ref, tiny_episodes, _cfg(tiny_episodes, 2, seed=attempt_seed(0, 0, 1)), progress=False)
    a = torch.load(run / "checkpoint.pt", weights_only=True)
    b = torch.load(ref / "checkpoint.pt", weights_only=True)
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    assert not list(run.glob("start*.pt"))
    others = [[json.loads(x) for x in (run / f"metrics_start{j}.jsonl").read_text().splitlines()] for j in (0, 2)]
    kept = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [len(o) for o in others] == [1, 1] and [r["epoch"] for r in kept] == [1, 2] and kept[0]["recon_gain"] == 5.0
    assert trainer.run_train_seconds(run) == pytest.approx(sum(r["seconds"] for r in others[0] + others[1] + kept))

    calls = []

    def stop_at_third(model, frames):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return [1.0, 5.0][len(calls) - 1]

    split = tmp_path / "split"
    split.mkdir()
    monkeypatch.setattr(trainer, "recon_gain", stop_at_third)
    with pytest.raises(KeyboardInterrupt):
        train(split, tiny_episodes, cfg, progress=False)
    assert (split / "start0.pt").exists() and (split / "start1.pt").exists()
    gains = iter([2.0, 0.0])
    monkeypatch.setattr(trainer, "recon_gain", lambda model, frames: next(gains))
    train(split, tiny_episodes, cfg, progress=False)
    c = torch.load(split / "checkpoint.pt", weights_only=True)
    assert c["starts"]["selected"] == 1
    for k in a["model"]:
        assert torch.equal(a["model"][k], c["model"][k]), k


def test_recon_gain_is_zero_for_a_decoder_that_ignores_the_latent_and_positive_when_it_uses_it(tiny_episodes):
    from newtonian_vae.models import build_model
    from newtonian_vae.models.codec import to_float_images
    from newtonian_vae.train.diagnostics import recon_gain

    torch.manual_seed(0)
    model = build_model(_cfg(tiny_episodes, 1))
    frames = torch.from_numpy(tiny_episodes.frames.reshape(-1, 64, 64, 3))[:40]
    images = to_float_images(frames)
    code = torch.arange(len(frames), dtype=torch.float32)[:, None].repeat(1, 2)
    model.encode = lambda f: (code[: len(f)], torch.ones_like(code[: len(f)]))
    model.decode = lambda x: images.mean(0, keepdim=True).expand(len(x), -1, -1, -1)
    assert recon_gain(model, frames) == 0.0
    model.decode = lambda x: images[x[:, 0].long()]  # draws each frame from its own code
    assert recon_gain(model, frames) > 0


@pytest.mark.slow
def test_the_early_check_mirrors_an_axis_that_the_action_moves_the_wrong_way(tmp_path, tiny_episodes, monkeypatch):
    from dataclasses import replace

    from newtonian_vae.train import trainer

    measured = iter([{"response_0": 0.1, "response_1": -0.1}, {"response_0": 0.1, "response_1": 0.1}])
    monkeypatch.setattr(trainer, "response_row", lambda *a, **k: next(measured))
    cfg = _cfg(tiny_episodes, 1)
    cfg = replace(cfg, train=replace(cfg.train, restarts=0, restart_epoch=1, reflect_flipped=True))
    run, ref = tmp_path / "run", tmp_path / "ref"
    run.mkdir(), ref.mkdir()
    _, summary = train(run, tiny_episodes, cfg, progress=False)
    assert summary["reflected"] == [{"seed": 0, "epoch": 1, "axis": 1, "response": -0.1}]
    assert summary["restarts"] == []  # mirrored, not restarted
    monkeypatch.setattr(trainer, "response_row", lambda *a, **k: {})
    train(ref, tiny_episodes, _cfg(tiny_episodes, 1), progress=False)
    frames = torch.from_numpy(tiny_episodes.frames[0])
    x = load_model(run)[0].encode_mean(frames)
    x_ref = load_model(ref)[0].encode_mean(frames)
    assert torch.allclose(x, x_ref * torch.tensor([1.0, -1.0]), atol=1e-6)


@pytest.mark.slow
def test_a_run_out_of_restarts_goes_on_with_a_warning(tmp_path, tiny_episodes, monkeypatch):
    from dataclasses import replace

    monkeypatch.setattr(decisions, "early_failures", lambda row, **_: ["forced failure"])
    cfg = _cfg(tiny_episodes, 2)
    cfg = replace(cfg, train=replace(cfg.train, restarts=1, restart_epoch=1))
    run = tmp_path / "run"
    run.mkdir()
    _, summary = train(run, tiny_episodes, cfg, progress=False)
    assert [r["seed"] for r in summary["restarts"]] == [0] and summary["epochs"] == 2
    assert any("no restarts left" in w for w in summary["warnings"])


@pytest.mark.parametrize(
    "name, signed", [("newtonian", True), ("full-newtonian", False), ("e2c", False), ("vae", False)]
)
def test_only_the_diagonal_newtonian_vae_is_checked_for_flipped_axes(tiny_episodes, name, signed):
    """A negative action response is a dead end only where C must be positive; the baselines
    get the decoder check alone."""
    from dataclasses import replace

    from newtonian_vae.models import build_model
    from newtonian_vae.train.diagnostics import signed_axes

    assert signed_axes(build_model(replace(_cfg(tiny_episodes, 1), model=name))) is signed


def _cli_train(data, run, epochs, *extra):
    """``nvae train`` on the tiny set: one start, no restarts (the point mass's own settings has 3 each)."""
    from newtonian_vae.cli import main

    return main(
        [
            "train",
            str(data),
            "--out",
            str(run),
            "--epochs",
            str(epochs),
            "--batch-size",
            "4",
            "--window",
            "5",
            "--starts",
            "1",
            "--restarts",
            "0",
            "--no-progress",
            *extra,
        ]
    )


@pytest.mark.slow
def test_a_resume_refuses_other_data_in_one_line_and_names_the_flags_it_ignores(
    tmp_path, tiny_episodes, tiny_data_file, capsys
):
    from pathlib import Path

    from newtonian_vae.train.run_files import data_digest

    run, other = tmp_path / "run", tmp_path / "other.npz"
    assert _cli_train(tiny_data_file, run, 1) == 0
    tiny_episodes.subset(slice(0, 5)).save(other)  # the same environment, action and image size
    capsys.readouterr()
    assert _cli_train(other, run, 2) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"trained on {Path(tiny_data_file).resolve()}" in err and f"not on {other.resolve()}" in err
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    digest = data_digest(tiny_episodes)
    assert state["epoch"] == 1 and state["config"]["data_digest"] == digest
    assert json.loads((run / "config.json").read_text())["data_digest"] == digest
    # its own data with other flags: one line names them, and the run's own settings train
    assert _cli_train(tiny_data_file, run, 2, "--batch-size", "2", "--seed", "5", "--kl-start", "3") == 0
    out = capsys.readouterr().out
    (line,) = [x for x in out.splitlines() if "ignored" in x]
    assert "--batch-size 2 (the run's: 4)" in line and "--seed 5 (the run's: 0)" in line
    assert "--kl-start" not in line and "--epochs 2" not in line  # 3 is the run's; the budget is taken
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    assert state["epoch"] == 2 and state["config"]["train"]["batch_size"] == 4 and state["config"]["train"]["seed"] == 0


@pytest.mark.slow
def test_train_refuses_to_resume_on_changed_data_and_a_run_without_a_digest_resumes(tmp_path, tiny_episodes):
    from newtonian_vae.errors import UserError
    from newtonian_vae.train.run_files import data_digest
    from newtonian_vae.workflow import run_training

    run = tmp_path / "run"
    run.mkdir()
    train(run, tiny_episodes, _cfg(tiny_episodes, 1), progress=False)
    with pytest.raises(UserError, match=r"tiny has changed since this run trained on it \(sha256 \w{12} then"):
        train(run, tiny_episodes.subset(slice(1, 6)), _cfg(tiny_episodes, 2), progress=False)
    # a run made before digests were recorded resumes, and records the digest of its data
    config = json.loads((run / "config.json").read_text())
    del config["data_digest"]
    (run / "config.json").write_text(json.dumps(config))
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    del state["config"]["data_digest"]
    torch.save(state, run / "checkpoint.pt")
    run_training(run, tiny_episodes, _cfg(tiny_episodes, 2), progress=False)
    assert torch.load(run / "checkpoint.pt", weights_only=True)["epoch"] == 2
    assert json.loads((run / "config.json").read_text())["data_digest"] == data_digest(tiny_episodes)


@pytest.mark.slow
def test_a_non_finite_loss_stops_in_one_line_and_the_lower_lr_it_names_resumes(
    tmp_path, tiny_data_file, monkeypatch, capsys
):
    import re

    from newtonian_vae.train import trainer

    run = tmp_path / "run"
    real_loss_fn = trainer.loss_fn
    monkeypatch.setattr(trainer, "loss_fn", lambda model, world: lambda batch, beta: (torch.tensor(float("nan")), {}))
    assert _cli_train(tiny_data_file, run, 1) == 2  # a new run: nothing is kept
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "epoch 1, batch 1, before the first checkpoint" in err
    assert not run.exists()
    monkeypatch.setattr(trainer, "loss_fn", real_loss_fn)
    assert _cli_train(tiny_data_file, run, 1) == 0
    monkeypatch.setattr(trainer, "loss_fn", lambda model, world: lambda batch, beta: (torch.tensor(float("nan")), {}))
    capsys.readouterr()
    assert _cli_train(tiny_data_file, run, 2) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "non-finite loss at epoch 2, batch 1" in err and "the last good checkpoint is epoch 1" in err
    lr = re.search(r"\(e\.g\. --lr ([0-9.e-]+)\)", err).group(1)
    assert float(lr) < 3e-4
    monkeypatch.setattr(trainer, "loss_fn", real_loss_fn)
    assert _cli_train(tiny_data_file, run, 2, "--lr", lr) == 0  # the way out the message gives
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    assert state["epoch"] == 2 and [g["lr"] for g in state["optimizer"]["param_groups"]] == [float(lr)]
    assert "--lr" in capsys.readouterr().out  # said in one line: "--lr X in place of the run's 0.0003"


@pytest.mark.slow
def test_resume_repairs_a_torn_last_metrics_line(tmp_path, tiny_episodes):
    run = tmp_path / "run"
    run.mkdir()
    train(run, tiny_episodes, _cfg(tiny_episodes, 1), progress=False)
    with open(run / "metrics.jsonl", "a") as f:  # epoch 2's row cut off as it was appended
        f.write('{"epoch": 2, "loss": -11')
    logs = []
    train(run, tiny_episodes, _cfg(tiny_episodes, 2), progress=False, log=logs.append)
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2]
    assert [x for x in logs if "dropped a torn last line" in x]


@pytest.mark.slow
@pytest.mark.parametrize(
    "select_epoch, restart_epoch", [(1, 2), (2, 1)], ids=["select-then-check", "check-then-select"]
)
def test_every_restart_takes_a_seed_not_tried_before(tmp_path, tiny_episodes, monkeypatch, select_epoch, restart_epoch):
    """Two starts and two restarts; the early check fails twice. Selected first, the selected start's
    restarts go on with its next attempt seeds (not its own seed again); checked first, each start's."""
    import re
    from dataclasses import replace

    from newtonian_vae.train import trainer

    gains = iter([1.0, 5.0])  # start 2 (seed 1,000,000) is selected
    monkeypatch.setattr(trainer, "recon_gain", lambda model, frames: next(gains, 0.0))
    failures = iter([["forced failure"]] * 2)
    monkeypatch.setattr(decisions, "early_failures", lambda row, **_: next(failures, []))
    cfg = _cfg(tiny_episodes, 2)
    cfg = replace(
        cfg, train=replace(cfg.train, starts=2, select_epoch=select_epoch, restarts=2, restart_epoch=restart_epoch)
    )
    run = tmp_path / "run"
    run.mkdir()
    logs = []
    _, summary = train(run, tiny_episodes, cfg, progress=False, log=logs.append)
    again = [int(s) for x in logs for s in re.findall(r"starting again with seed (\d+)", x)]
    tried = [0, 1_000_000, *again]  # the first attempt of each start, then every restart's
    assert len(again) == 2 and len(set(tried)) == len(tried), logs
    assert len({r["seed"] for r in summary["restarts"]}) == 2
    if select_epoch < restart_epoch:  # the run ends as the run of the selected start's third attempt seed
        assert again == [attempt_seed(0, 1, 1), attempt_seed(0, 2, 1)]
        ref = tmp_path / "ref"
        ref.mkdir()
        monkeypatch.setattr(decisions, "early_failures", lambda row, **_: [])
        train(ref, tiny_episodes, _cfg(tiny_episodes, 2, seed=again[-1]), progress=False)
        a = torch.load(run / "checkpoint.pt", weights_only=True)
        b = torch.load(ref / "checkpoint.pt", weights_only=True)
        for k in a["model"]:
            assert torch.equal(a["model"][k], b["model"][k]), k


@pytest.mark.slow
def test_the_transition_stays_at_its_constant_start_through_its_warmup_epochs(tmp_path, tiny_episodes):
    """``transition_warmup``: A = 0, B = -1, dt^2 C = action_gain_init, whatever the input, for the
    first epochs; then ``f`` trains."""
    cfg = _cfg(tiny_episodes, 1, transition_warmup=1, action_gain_init=0.5)
    model, _ = train(tmp_path / "a", tiny_episodes, cfg, progress=False)
    x, v, u = (torch.randn(50, 2) * 10 for _ in range(3))
    a, b, c = model.transition.matrices(x, v, u)
    assert torch.equal(a, torch.zeros_like(a)) and torch.allclose(b, -torch.ones_like(b))
    assert torch.allclose(tiny_episodes.dt**2 * c, torch.full_like(c, 0.5), rtol=1e-5)
    model, _ = train(
        tmp_path / "a", tiny_episodes, _cfg(tiny_episodes, 2, transition_warmup=1, action_gain_init=0.5), progress=False
    )
    assert model.transition.f[-1].weight.abs().max() > 0  # free from epoch 2


class _Killed(Exception):
    """Stands in for a kill: raised before a file step, so that none of the steps after it run."""


def _run_files(run) -> dict:
    """What a run leaves on disk, without the timings: every metrics file's rows, the checkpoint's
    weights and records, and the names of any other files."""
    timing = {"seconds", "frames_per_s"}
    files = {}
    for path in sorted(run.iterdir()):
        if path.suffix == ".jsonl":
            rows = [json.loads(x) for x in path.read_text().splitlines() if x]
            files[path.name] = [{k: v for k, v in r.items() if k not in timing} for r in rows]
        elif path.name == "checkpoint.pt":
            c = torch.load(path, weights_only=True)
            files[path.name] = {
                "epoch": c["epoch"],
                "restarts": c["restarts"],
                "starts": c["starts"],
                "model": {k: v.tolist() for k, v in c["model"].items()},
            }
        elif path.is_file():
            files[path.name] = "present"
    return files


@pytest.mark.slow
def test_a_run_killed_before_any_file_step_resumes_to_the_files_of_one_never_stopped(
    tmp_path, tiny_episodes, monkeypatch
):
    """A restart, a start set aside and a start selection each change several files. Killed before
    each file step in turn (checkpoint, metrics row, copy, move, removal) and resumed, the run ends
    with the same weights, records and metrics files as a run that never stopped, and no start
    checkpoint left behind."""
    from dataclasses import replace

    from newtonian_vae.train import run_files, trainer

    # deterministic in the model's state, so that a resumed run takes the same decisions
    monkeypatch.setattr(trainer, "recon_gain", lambda model, frames: float(next(model.parameters()).detach().sum()))
    monkeypatch.setattr(decisions, "early_failures", lambda row, **_: ["forced failure"] if row["attempt"] == 0 else [])
    cfg = _cfg(tiny_episodes, 3)
    cfg = replace(cfg, train=replace(cfg.train, starts=2, select_epoch=2, restarts=1, restart_epoch=1))
    steps = ("save_checkpoint", "copy_text", "move", "remove", "append_jsonl")
    real = {name: getattr(run_files, name) for name in steps}
    calls = []

    def counted(name, kill_at):
        def step(*args, **kwargs):
            calls.append(name)
            if len(calls) == kill_at:
                raise _Killed(name)
            return real[name](*args, **kwargs)

        return step

    def run_to(path, kill_at=None):
        calls.clear()
        for name in steps:
            monkeypatch.setattr(run_files, name, counted(name, kill_at))
        return train(path, tiny_episodes, cfg, progress=False, log=lambda *_: None)

    straight = tmp_path / "straight"
    straight.mkdir()
    _, summary = run_to(straight)
    assert len(summary["restarts"]) == 1 and summary["selected"] == 0  # the kept start is not the last one
    expected, n_steps = _run_files(straight), len(calls)
    assert {"metrics_attempt0.jsonl", "metrics_start1.jsonl"} <= set(expected) and "start0.pt" not in expected
    for kill_at in range(1, n_steps + 1):
        run = tmp_path / f"killed_{kill_at}"
        run.mkdir()
        with pytest.raises(_Killed) as killed:
            run_to(run, kill_at)
        run_to(run)
        got = _run_files(run)
        assert set(got) == set(expected), (kill_at, killed.value)
        for name in expected:
            assert got[name] == expected[name], (kill_at, killed.value, name)


@pytest.mark.slow
def test_readings_every_k_epochs_leave_the_weights_and_the_last_statistics_of_a_run_read_every_epoch(
    tmp_path, tiny_episodes
):
    from dataclasses import replace

    every, sparse = _cfg(tiny_episodes, 5), _cfg(tiny_episodes, 5)
    sparse = replace(sparse, train=replace(sparse.train, measure_every=4, restarts=1))
    every = replace(every, train=replace(every.train, restarts=1))
    train(tmp_path / "every", tiny_episodes, every, progress=False, log=lambda *_: None)
    train(tmp_path / "sparse", tiny_episodes, sparse, progress=False, log=lambda *_: None)
    a, b = (torch.load(tmp_path / r / "checkpoint.pt", weights_only=True) for r in ("every", "sparse"))
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])
    assert a["latent_stats"] == b["latent_stats"]
    rows = [json.loads(x) for x in (tmp_path / "sparse" / "metrics.jsonl").read_text().splitlines()]
    # read: the first epoch (no statistics yet), the early check's (3), every 4th, the last (5)
    assert ["recon_gain" in r for r in rows] == [True, False, True, True, True]


@pytest.mark.slow
def test_a_resume_takes_the_new_measure_every_and_names_no_ignored_setting(tmp_path, tiny_data_file, capsys):
    """How often a run reads changes no weight, so a resume takes the new value, as it takes --epochs."""
    run = tmp_path / "run"
    assert _cli_train(tiny_data_file, run, 1) == 0
    capsys.readouterr()
    assert _cli_train(tiny_data_file, run, 2, "--measure-every", "3") == 0
    assert json.loads((run / "config.json").read_text())["train"]["measure_every"] == 3
    assert "ignored" not in capsys.readouterr().out
