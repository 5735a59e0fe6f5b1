"""End-to-end runs of the ``nvae`` commands with tiny budgets, and their error handling."""

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from newtonian_vae.cli import main
from newtonian_vae.data.episodes import load


def nvae(*args) -> int:
    return main([str(a) for a in args])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    assert nvae("collect", "point_mass", "--episodes", 4, "--steps", 10, "--out", root / "data", "--no-progress") == 0
    run = root / "run"
    assert (
        nvae(
            "train",
            root / "data",
            "--out",
            run,
            "--epochs",
            1,
            "--batch-size",
            4,
            "--window",
            5,
            "--no-progress",
            "--seed",
            1,
        )
        == 0
    )
    return root, run


@pytest.mark.slow
def test_collect_train_eval_control_end_to_end(trained, tmp_path):
    root, run = trained
    assert {p.name for p in run.iterdir()} >= {"config.json", "checkpoint.pt", "metrics.jsonl", "tensorboard"}
    assert nvae("eval", run, "--episodes", 2, "--steps", 6, "--json", tmp_path / "eval.json") == 0
    ev = json.loads((tmp_path / "eval.json").read_text())
    assert {a["coordinate"] for a in ev["axes"]} == {"x", "y"}
    assert len(ev["weak_response"]) == 2 and all(0 <= w <= 1 for w in ev["weak_response"])
    assert (run / "eval" / "latent_space.png").stat().st_size > 1000
    assert (run / "eval" / "reconstructions.png").exists()
    fold = ev["fold"]
    assert fold["grid"] == [33, 33] and 0.0 <= fold["folded_fraction"] <= fold["weak_fraction"] <= 1.0
    assert (run / "eval" / "fold_map.png").stat().st_size > 1000
    out = tmp_path / "control.json"
    assert nvae("control", run, "--episodes", 2, "--steps", 3, "--gains", "8", "--gains", "8,2,0.5", "--json", out) == 0
    res = json.loads(out.read_text())
    assert set(res["controllers"]) == {"P", "PID"}
    ep = res["controllers"]["PID"]["episodes"][0]
    assert len(ep["distances"]) == 4 and ep["initial_distance"] == ep["distances"][0]
    assert 0.0 <= res["controllers"]["P"]["success_rate"] <= 1.0 and res["threshold"] == 0.03
    assert (run / "control" / "convergence.png").exists()
    assert (run / "control" / "trajectories_P.png").exists()
    # A later call without P: its figure does not stay beside the new results looking current.
    assert nvae("control", run, "--episodes", 2, "--steps", 3, "--gains", "8,2,0.5", "--json", out) == 0
    assert not (run / "control" / "trajectories_P.png").exists() and (run / "control" / "trajectories_PID.png").exists()


def test_control_is_reproducible_under_a_seed(trained, tmp_path):
    _, run = trained
    for name in ("a", "b"):
        assert (
            nvae("control", run, "--episodes", 2, "--steps", 3, "--seed", 5, "--json", tmp_path / f"{name}.json") == 0
        )
    a, b = (json.loads((tmp_path / f"{n}.json").read_text())["controllers"] for n in "ab")
    for res in (*a.values(), *b.values()):
        res.pop("seconds_per_step")  # wall time, not a result
    assert a == b


@pytest.mark.slow
def test_demo_tiny_preset(tmp_path, capsys):
    assert (
        nvae("demo", "point_mass", "--preset", "tiny", "--out", tmp_path / "demo", "--json", tmp_path / "s.json") == 0
    )
    summary = json.loads((tmp_path / "s.json").read_text())
    assert set(summary["success"]) == {"P", "PID"} and len(summary["correlations"]) == 2
    assert "PID control" in capsys.readouterr().out
    demo = tmp_path / "demo"
    assert json.loads((demo / "summary.json").read_text())["success"] == summary["success"]
    assert (demo / "summary.md").read_text().startswith("# NewtonianVAE demo on point_mass")
    saved = json.loads((demo / "run" / "config.json").read_text())
    assert saved["train"]["measure_every"] == 5 and saved["sources"]["train.measure_every"] == "flag"
    # Again on the finished run: reused as it is, every phase counted.
    config = (demo / "run" / "config.json").read_bytes()
    logs = sorted((demo / "run" / "tensorboard").iterdir())
    assert nvae("demo", "point_mass", "--preset", "tiny", "--out", demo) == 0
    out = capsys.readouterr().out
    assert "training a NewtonianVAE" not in out and "resuming" not in out and "reused the finished run" in out
    assert "eval and control reused" in out.split("wall time")[1]
    assert json.loads((demo / "summary.json").read_text())["success"] == summary["success"]
    assert (demo / "run" / "config.json").read_bytes() == config
    assert sorted((demo / "run" / "tensorboard").iterdir()) == logs
    # Another preset or budget in the same folder: refused before any work, naming the difference
    # (it used to resume the tiny run on the tiny data and title the summary "(default)").
    err = _error(capsys, "demo", "point_mass", "--epochs", 2, "--out", demo)
    assert "preset 'tiny' (now 'default')" in err and "epochs" in err
    assert (demo / "run" / "config.json").read_bytes() == config
    assert "(preset tiny, " in (demo / "summary.md").read_text().splitlines()[0]


def _error(capsys, *args) -> str:
    assert nvae(*args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_an_output_that_cannot_be_written_fails_before_the_work(tmp_path, capsys, trained, monkeypatch):
    """--out or --json under a regular file, or --json naming a folder: one line, and the work
    (collection, the eval) never starts, so nothing is lost."""
    from newtonian_vae import workflow
    from newtonian_vae.data import collect

    def started(*_, **__):
        raise AssertionError("the work started before the output was checked")

    # the handlers import the work's functions when they run: patched where they are defined
    monkeypatch.setattr(collect, "random_rollouts", started)
    monkeypatch.setattr(workflow, "evaluate_run", started)
    root, run = trained
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    err = _error(capsys, "collect", "point_mass", "--out", blocker / "data")
    assert "--out" in err and "is a file" in err
    assert "is a file; give a folder" in _error(capsys, "collect", "point_mass", "--out", blocker)
    err = _error(capsys, "eval", run, "--json", blocker / "deeper" / "eval.json")
    assert "--json" in err and "a_file is a file" in err
    assert "is a folder; give a file" in _error(capsys, "eval", run, "--json", tmp_path)
    assert blocker.read_text() == "not a folder" and sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


@pytest.mark.slow
def test_very_little_data_trains_or_is_refused_up_front(tmp_path, capsys):
    """2 episodes x 5 steps crashed after epoch 1 (k nearest neighbours out of bounds); episodes
    shorter than one window are refused before anything is written, naming the minimum."""
    assert nvae("collect", "point_mass", "--episodes", 2, "--steps", 5, "--out", tmp_path / "d5", "--no-progress") == 0
    run = tmp_path / "r5"
    assert nvae("train", tmp_path / "d5", "--out", run, "--epochs", 2, "--starts", 1, "--no-progress") == 0
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 2
    assert nvae("collect", "point_mass", "--episodes", 1, "--steps", 3, "--out", tmp_path / "d3", "--no-progress") == 0
    capsys.readouterr()
    err = _error(capsys, "train", tmp_path / "d3", "--out", tmp_path / "r3")
    assert "shorter than one training window (--window 6); record at least 5 steps" in err
    err = _error(capsys, "train", tmp_path / "d5", "--out", tmp_path / "r3", "--val-frames", 2)
    assert "leave 4 to train on after --val-frames 2" in err and "at least 7 steps" in err
    assert not (tmp_path / "r3").exists()


def test_bad_input_gives_one_line_errors(tmp_path, capsys, trained):
    root, run = trained
    assert "unknown environment 'nope'" in _error(capsys, "collect", "nope", "--out", tmp_path / "x")
    assert not (tmp_path / "x").exists()
    assert "no such data file" in _error(capsys, "train", tmp_path / "missing.npz", "--out", tmp_path / "r")
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"garbage")
    message = _error(capsys, "train", corrupt, "--out", tmp_path / "r")
    assert "not an episodes file" in message and "allow_pickle" not in message
    assert not (tmp_path / "r").exists() and corrupt.read_bytes() == b"garbage"
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert "not a run directory" in _error(capsys, "train", root / "data", "--out", other)
    assert [p.name for p in other.iterdir()] == ["notes.txt"]
    assert "not a run directory" in _error(capsys, "eval", other)
    assert "no such run directory" in _error(capsys, "control", tmp_path / "none")
    assert "--gains" in _error(capsys, "control", run, "--gains", "fast")
    assert "--episodes" in _error(capsys, "collect", "point_mass", "--episodes", 0, "--out", tmp_path / "y")
    assert "--limit-margin" in _error(capsys, "collect", "point_mass", "--limit-margin", -1, "--out", tmp_path / "y")
    assert not (tmp_path / "y").exists()
    assert "--epochs" in _error(capsys, "train", root / "data", "--out", tmp_path / "r2", "--epochs", 0)
    assert not (tmp_path / "r2").exists()
    assert "--window must be at least 2 + --horizon = 6" in _error(
        capsys, "train", root / "data", "--out", tmp_path / "r3", "--horizon", 4, "--window", 5
    )
    assert not (tmp_path / "r3").exists()
    assert "--horizon" in _error(capsys, "train", root / "data", "--out", tmp_path / "r4", "--horizon", 0)
    assert "already holds episodes.npz" in _error(capsys, "collect", "point_mass", "--out", root / "data")


def test_non_finite_data_is_rejected_without_touching_it(tmp_path, capsys, tiny_episodes):
    path = tmp_path / "nan.npz"
    ep = tiny_episodes.subset(slice(None))
    fields = dict(
        frames=ep.frames,
        actions=ep.actions.copy(),
        states=ep.states,
        dt=np.float64(0.5),
        env=np.str_("point_mass"),
        seed=np.int64(0),
        version=np.int64(1),
        demonstration=ep.demonstration,
    )
    fields["actions"][0, 0, 0] = np.inf
    np.savez(path, **fields)
    before = path.read_bytes()
    assert "non-finite" in _error(capsys, "train", path, "--out", tmp_path / "run")
    assert path.read_bytes() == before and not (tmp_path / "run").exists()


def test_training_resumes_an_existing_run(trained, capsys):
    root, run = trained
    before = len((run / "metrics.jsonl").read_text().splitlines())
    assert nvae("train", root / "data", "--out", run, "--epochs", 2, "--no-progress", "--seed", 1) == 0
    assert "resuming" in capsys.readouterr().out
    assert len((run / "metrics.jsonl").read_text().splitlines()) == before + 1


def test_help_states_each_default_once(capsys):
    from newtonian_vae.cli import main

    for command in ("train", "sweep", "dmp", "imitate"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "(default: None)" not in text and not re.search(r"\(default:[^)]*\) \(default:", text), command


def test_the_top_level_help_gives_examples(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "examples:" in out and "\n  nvae demo point_mass" in out and "nvae COMMAND --help" in out


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "newtonian_vae.cli", "train", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--kl-start" in out.stdout and "default" in out.stdout


@pytest.mark.slow
def test_sweep_tiny_preset_end_to_end(tmp_path):
    out = tmp_path / "sweep"
    assert nvae("sweep", "point_mass", "--seed-count", 2, "--preset", "tiny", "--out", out) == 0
    result = json.loads((out / "sweep.json").read_text())
    assert [r["seed"] for r in result["runs"]] == [0, 1]
    assert {"min_abs_correlation", "PID_success", "P_success"} <= set(result["spread"])
    table = (out / "sweep.md").read_text()
    assert table.count("\n| ") >= 3 and "worst seed" in table
    # the two seeds differ only in the training seed: same data, different weights
    a, b = (json.loads((out / f"seed_{s}" / "config.json").read_text()) for s in (0, 1))
    assert a["data"] == b["data"] and a["train"]["seed"] != b["train"]["seed"]
    assert result["data_seed"] == 0 and "data seed 0" in table
    # run again: finished seeds are neither trained nor evaluated again, and give the same rows;
    # other control goals evaluate again
    assert nvae("sweep", "point_mass", "--seed-count", 2, "--preset", "tiny", "--out", out) == 0
    again = json.loads((out / "sweep.json").read_text())
    assert all(r["reused_row"] for r in again["runs"])
    assert [r["success"] for r in again["runs"]] == [r["success"] for r in result["runs"]]
    assert nvae("sweep", "point_mass", "--seed-count", 1, "--preset", "tiny", "--out", out, "--control-seed", 5) == 0
    assert not json.loads((out / "sweep.json").read_text())["runs"][0]["reused_row"]


@pytest.mark.slow
def test_sweep_trains_the_model_named_and_refuses_a_transition_setting(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert "the transition is chosen by the model" in _error(
        capsys,
        "sweep",
        "point_mass",
        "--seed-count",
        1,
        "--preset",
        "tiny",
        "--out",
        out,
        "--set",
        "newtonian.transition=fixed",
    )
    assert not out.exists()
    args = ("sweep", "point_mass", "--seed-count", 1, "--preset", "tiny", "--out", out, "--model", "fixed-newtonian")
    assert nvae(*args) == 0
    result = json.loads((out / "sweep.json").read_text())
    assert result["model"] == "fixed-newtonian" and "`fixed-newtonian`" in (out / "sweep.md").read_text()
    tr = result["runs"][0]["transition"]
    assert tr["A"] == [0.0, 0.0] and tr["B"] == [0.0, 0.0]
    assert json.loads((out / "seed_0" / "config.json").read_text())["model"] == "fixed-newtonian"


@pytest.mark.slow
def test_sweep_data_seed_is_used_and_checked(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert (
        nvae(
            "sweep",
            "point_mass",
            "--seed-count",
            1,
            "--preset",
            "tiny",
            "--out",
            out,
            "--data-seed",
            5,
            "--control-seed",
            9,
        )
        == 0
    )
    result = json.loads((out / "sweep.json").read_text())
    assert result["data_seed"] == 5 and result["control_seed"] == 9
    capsys.readouterr()
    # another data seed in the same folder: refused before any work, naming it
    assert "data_seed 5 (now 6)" in _error(
        capsys, "sweep", "point_mass", "--seed-count", 1, "--preset", "tiny", "--out", out, "--data-seed", 6
    )


@pytest.mark.slow
def test_compare_tiny_preset_end_to_end(tmp_path, monkeypatch):
    out = tmp_path / "cmp"
    assert nvae("compare", "point_mass", "--preset", "tiny", "--out", out, "--models", "newtonian", "e2c", "vae") == 0
    report = json.loads((out / "report.json").read_text())
    assert set(report["models"]) == {"newtonian", "e2c", "vae"}
    first = {m: v["per_seed"][0] for m, v in report["models"].items()}
    assert "MPC" in first["e2c"]["success"] and "MPC" not in first["vae"]["success"]
    assert first["newtonian"]["control_axes"] == [0, 1]
    assert (out / "latent_spaces.png").exists() and (out / "convergence_PID.png").exists()
    assert "| e2c | 0 |" in (out / "report.md").read_text()
    assert "validation goals (seed 777" in (out / "report.md").read_text()

    from newtonian_vae import workflow

    def no_control(*a, **k):
        raise AssertionError("control ran again on a finished run")

    monkeypatch.setattr(workflow, "control_run", no_control)  # a second call reuses every result
    assert nvae("compare", "point_mass", "--preset", "tiny", "--out", out, "--models", "newtonian", "e2c", "vae") == 0
    again = json.loads((out / "report.json").read_text())
    assert again["models"] == report["models"]
    with pytest.raises(AssertionError, match="control ran again"):  # other goals: control runs
        nvae("compare", "point_mass", "--preset", "tiny", "--out", out, "--models", "vae", "--control-seed", "5")


@pytest.mark.slow
def test_compare_over_training_seeds_reports_mean_and_spread_and_two_jobs_give_the_same_runs(tmp_path):
    import torch

    out = tmp_path / "cmp"
    args = [
        "compare",
        "point_mass",
        "--preset",
        "tiny",
        "--models",
        "newtonian",
        "vae",
        "--seed-count",
        2,
        "--control-seed",
        4711,
    ]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # what each --jobs worker runs on
    try:
        assert nvae(*args, "--out", out) == 0
    finally:
        torch.set_num_threads(threads)
    report = json.loads((out / "report.json").read_text())
    assert report["seeds"] == [0, 1] and report["control_seed"] == 4711
    for name in ("newtonian", "vae"):
        per_seed = report["models"][name]["per_seed"]
        assert [r["seed"] for r in per_seed] == [0, 1] and (out / name / "seed_1" / "checkpoint.pt").exists()
        agg = report["models"][name]["aggregate"]["success"]["PID"]
        values = [r["success"]["PID"] for r in per_seed]
        assert agg["mean"] == np.mean(values) and agg["sd"] == np.std(values, ddof=1)
    text = (out / "report.md").read_text()
    assert "goals of seed 4711 (their role not stated" in text and "Mean ± sample sd over 2 training seeds" in text
    assert "| vae | 1 |" in text

    (tmp_path / "two" / "data").mkdir(parents=True)
    shutil.copy(out / "data" / "episodes.npz", tmp_path / "two" / "data" / "episodes.npz")
    assert nvae(*args, "--out", tmp_path / "two", "--jobs", 2) == 0
    two = json.loads((tmp_path / "two" / "report.json").read_text())
    keep = ("seed", "correlations", "min_abs_correlation", "fold", "success", "mean_final_distance", "epochs")
    for name in ("newtonian", "vae"):
        assert [{k: r[k] for k in keep} for r in two["models"][name]["per_seed"]] == [
            {k: r[k] for k in keep} for r in report["models"][name]["per_seed"]
        ]
    assert nvae(*args, "--out", tmp_path / "bad", "--jobs", 0) == 2 and not (tmp_path / "bad").exists()


@pytest.mark.slow
def test_compare_keeps_one_run_layout_so_more_seeds_resume_the_first(tmp_path):
    out = tmp_path / "cmp"
    args = ["compare", "point_mass", "--preset", "tiny", "--models", "vae", "--control-seed", 4711, "--out", out]
    assert nvae(*args, "--seed-count", 1) == 0
    first = out / "vae" / "seed_0" / "checkpoint.pt"
    stamp = first.stat().st_mtime_ns
    assert nvae(*args, "--seed-count", 2) == 0
    assert first.stat().st_mtime_ns == stamp and (out / "vae" / "seed_1" / "checkpoint.pt").exists()
    assert not (out / "vae" / "checkpoint.pt").exists()


def test_pipeline_commands_reject_unknown_envs_and_settings(tmp_path, capsys):
    assert "unknown environment 'moon'" in _error(capsys, "demo", "moon", "--out", tmp_path / "d")
    assert "unknown environment 'moon'" in _error(capsys, "sweep", "moon", "--out", tmp_path / "s")
    assert "unknown setting" in _error(
        capsys, "sweep", "point_mass", "--preset", "tiny", "--out", tmp_path / "s", "--set", "newtonian.nope=1"
    )
    assert "--preset" in _error(capsys, "demo", "point_mass", "--preset", "huge", "--out", tmp_path / "d")


def test_environment_settings_fill_unset_flags_and_yield_to_given_ones(tmp_path):
    from newtonian_vae.cli import _parser
    from newtonian_vae.cli.train import config_from_args
    from newtonian_vae.data.episodes import Episodes
    from newtonian_vae.pipeline import get_preset, run_config
    from newtonian_vae.presets import ENV_SETTINGS

    rng = np.random.default_rng(0)
    episodes = Episodes(
        rng.integers(0, 255, (2, 5, 64, 64, 3), dtype=np.uint8),
        rng.uniform(-1, 1, (2, 4, 2)).astype(np.float32),
        np.zeros((2, 5, 4)),
        0.1,
        "reacher",
        0,
    )
    reacher = ENV_SETTINGS["reacher"]
    args = _parser().parse_args(["train", "data.npz", "--out", str(tmp_path / "r")])
    cfg = config_from_args(args, episodes)
    std = float(reacher["codec.decoder_std"])
    assert cfg.newtonian.decoder_std == cfg.e2c.decoder_std == cfg.vae.decoder_std == std  # every model's codec
    assert cfg.newtonian.action_gain_min == float(reacher["newtonian.action_gain_min"])
    assert cfg.train.kl_low == float(reacher["train.kl_low"])
    assert cfg.newtonian.transition_warmup == int(reacher["newtonian.transition_warmup"]) == 3
    assert cfg.newtonian.transition_std == float(reacher["newtonian.transition_std"]) == 0.03
    args = _parser().parse_args(["train", "data.npz", "--out", str(tmp_path / "r"), "--transition-std", "0.1"])
    assert config_from_args(args, episodes).newtonian.transition_std == 0.1  # a flag given wins
    args = _parser().parse_args(["train", "data.npz", "--out", str(tmp_path / "r"), "--decoder-std", "0.1"])
    assert config_from_args(args, episodes).newtonian.decoder_std == 0.1
    preset = get_preset("reacher", "tiny")
    cfg = run_config(episodes, tmp_path / "data.npz", preset, 0, "cpu", {"newtonian.decoder_std": "0.2"})
    assert cfg.newtonian.decoder_std == 0.2 and cfg.train.kl_low == float(reacher["train.kl_low"])
    assert cfg.e2c.decoder_std == cfg.vae.decoder_std == std
    point_mass = Episodes(episodes.frames, episodes.actions, episodes.states, 0.5, "point_mass", 0)
    cfg = run_config(point_mass, tmp_path / "data.npz", get_preset("point_mass", "tiny"), 0, "cpu")
    assert cfg.newtonian.decoder_std == 0.1 and cfg.newtonian.action_gain_min == 0.0


def test_no_flag_is_read_from_a_prefix_and_the_version_is_printed(capsys, tmp_path):
    """argparse's prefix matching read `nvae sweep ENV --seed 3` as `--seeds 3` and started a sweep."""
    assert "unrecognized arguments: --control 3" in _error(
        capsys, "sweep", "point_mass", "--control", 3, "--out", tmp_path / "s"
    )
    assert not (tmp_path / "s").exists()
    assert "--epoch" in _error(capsys, "train", tmp_path, "--out", tmp_path / "run", "--epoch", 1)
    with pytest.raises(SystemExit) as e:
        nvae("--version")
    assert e.value.code == 0 and capsys.readouterr().out.startswith("nvae ")


def test_every_command_that_runs_a_model_takes_device(tmp_path, capsys, trained):
    """imitate and dmp ran on the CPU only; each command that runs a model names a bad --device in
    one line before any work (export runs on the CPU its bundle is for, and says so in its help)."""
    root, run = trained
    for command in ("train", "eval", "control", "demo", "compare", "sweep", "imitate", "dmp", "export"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = capsys.readouterr().out
        assert ("Runs on the CPU" in text) if command == "export" else ("--device" in text), command
    out = tmp_path / "out"
    for command, rest in {
        "imitate": [run, root / "data", "--out", out],
        "dmp": [run, "--out", out],
        "eval": [run],
        "control": [run],
    }.items():
        err = _error(capsys, command, *rest, "--device", "tpu")
        assert "--device must be cpu or cuda, got 'tpu'" in err, command
    assert not out.exists()


def test_checkpoints_and_result_files_record_the_code_that_made_them(trained, tmp_path):
    import torch

    from newtonian_vae.provenance import code_version

    root, run = trained
    here = code_version()["version"]
    assert torch.load(run / "checkpoint.pt", weights_only=True)["code"]["version"] == here
    assert nvae("eval", run, "--episodes", 2, "--steps", 5, "--json", tmp_path / "eval.json") == 0
    assert json.loads((tmp_path / "eval.json").read_text())["code_version"]["version"] == here


def test_segment_labels_every_step_of_every_episode_and_writes_the_goals(tiny_pm_run, tmp_path, capsys):
    out = tmp_path / "seg"
    js = tmp_path / "seg.json"
    argv = ["segment", str(tiny_pm_run), "--components", "2", "--fit-starts", "1", "--out", str(out), "--json", str(js)]
    assert main(argv) == 0
    result = json.loads((out / "segmentation.json").read_text())
    assert json.loads(js.read_text()) == {**result, "written_by": "nvae segment"}
    episodes = load(json.loads((tiny_pm_run / "config.json").read_text())["data"])
    assert len(result["labels"]) == episodes.num_episodes
    assert all(len(labels) == episodes.actions.shape[1] for labels in result["labels"])
    assert {g["component"] for g in result["goals"]} == {0, 1}
    assert sum(g["steps"] for g in result["goals"]) == episodes.actions.size // episodes.action_dim
    assert result["chart"] == "action" and result["code_version"]["commit"]
    assert set(result["chart_step_residual"]) == {"fitted", "held_out"} and result["chart_step_residual"]["fitted"] > 0
    assert (out / "goals.png").exists()


@pytest.mark.slow
def test_train_json_is_the_summary_of_the_run_it_trained(tiny_data_file, tmp_path):
    run, js = tmp_path / "run", tmp_path / "train.json"
    argv = ["train", str(tiny_data_file), "--out", str(run), "--epochs", "1", "--batch-size", "4", "--window", "5"]
    assert main([*argv, "--json", str(js), "--no-progress"]) == 0
    summary = json.loads(js.read_text())
    assert summary["run"] == str(run) and summary["epochs"] == 1 and summary["written_by"] == "nvae train"
    assert summary["code_version"]["commit"] and summary["seconds"] > 0
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    assert summary["last"]["loss"] == rows[-1]["loss"]


def test_segment_refuses_a_bad_flag_in_one_line(tiny_pm_run, tmp_path, capsys):
    assert main(["segment", str(tiny_pm_run), "--components", "0", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["nvae segment: error: --components must be at least 1, got 0"]
    assert not (tmp_path / "s").exists()


@pytest.mark.slow
def test_a_run_on_32_pixel_frames_is_evaluated_and_controlled_at_its_own_size(tmp_path):
    data, run = tmp_path / "data", tmp_path / "run"
    collect = ["collect", "point_mass", "--episodes", "2", "--steps", "5", "--image-size", "32", "--out", str(data)]
    assert main(collect) == 0
    assert load(data).frames.shape[2:] == (32, 32, 3)
    train = ["train", str(data), "--out", str(run), "--epochs", "1", "--batch-size", "2", "--window", "4"]
    assert main([*train, "--no-progress"]) == 0
    assert json.loads((run / "config.json").read_text())["newtonian"]["broadcast_grid"] == 4  # 32 / 8
    # the goal images are rendered at the run's size, or the encoder would refuse them
    assert main(["control", str(run), "--episodes", "1", "--steps", "2", "--no-progress"]) == 0


def test_collect_refuses_an_image_size_the_encoder_cannot_halve_four_times(tmp_path, capsys):
    assert main(["collect", "point_mass", "--image-size", "40", "--out", str(tmp_path / "d")]) == 2
    assert capsys.readouterr().err.strip() == (
        "nvae collect: error: --image-size must be a positive multiple of 16 (the encoder halves it 4 times), got 40"
    )
    assert not (tmp_path / "d" / "episodes.npz").exists()
