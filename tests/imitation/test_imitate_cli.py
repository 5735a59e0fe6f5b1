"""``nvae imitate`` end to end on a tiny reacher run, and its errors on bad input."""

import json

import pytest

from newtonian_vae.cli import main


def nvae(*args) -> int:
    return main([str(a) for a in args])


@pytest.fixture(scope="module")
def reacher_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("imitate")
    assert nvae("collect", "reacher", "--episodes", 4, "--steps", 10, "--out", root / "data", "--no-progress") == 0
    assert (
        nvae(
            "train",
            root / "data",
            "--out",
            root / "run",
            "--epochs",
            1,
            "--batch-size",
            4,
            "--window",
            5,
            "--no-progress",
        )
        == 0
    )
    assert nvae("collect", "reacher", "--demos", 3, "--steps", 40, "--out", root / "demos", "--no-progress") == 0
    return root


@pytest.mark.slow
def test_tiny_imitate_runs_end_to_end(reacher_run, tmp_path):
    out, js = tmp_path / "imitate", tmp_path / "table.json"
    args = [
        "imitate",
        reacher_run / "run",
        reacher_run / "demos",
        "--demo-counts",
        "1,2",
        "--rollouts",
        2,
        "--preset",
        "tiny",
        "--gail-demos",
        2,
        "--out",
        out,
        "--json",
        js,
        "--no-progress",
        "--seed",
        3,
    ]
    assert nvae(*args) == 0
    result = json.loads(js.read_text())
    cells = {(r["method"], r["demos"], r["noise"]) for r in result["rows"]}
    assert cells == {(m, n, e) for m in ("switching-p", "lstm") for n in (1, 2) for e in (0.0, 0.25)} | {
        ("gail", 2, 0.0),
        ("demonstrator", 0, 0.0),
        ("demonstrator", 0, 0.25),
    }
    for r in result["rows"]:
        assert len(r["rewards"]) == 2 and all(0 <= x <= 3 for x in r["rewards"]) and r["mean"] == sum(r["rewards"]) / 2
    assert {g["component"] for g in result["goals"] if g["demos"] == 1} == {0, 1, 2}
    assert all(0 <= g["ball"] <= 2 and g["end_effector_error"] >= 0 for g in result["goals"])
    assert "total" in result["seconds"] and (out / "table.md").read_text().startswith("# Table 1")
    assert "| ceiling | scripted demonstrator (true state) |" in (out / "table.md").read_text()
    for name in ("goals.png", "segmentation.png", "rollouts.png"):
        assert (out / name).stat().st_size > 1000
    # The same seed gives the same table.
    assert (
        nvae(*args[:-7], "--out", tmp_path / "again", "--json", tmp_path / "again.json", "--no-progress", "--seed", 3)
        == 0
    )
    again = json.loads((tmp_path / "again.json").read_text())
    assert [r["rewards"] for r in again["rows"]] == [r["rewards"] for r in result["rows"]]
    assert again["goals"] == result["goals"]


def test_no_ceiling_leaves_out_the_demonstrator_and_noise_std_sets_the_noisy_rows(reacher_run, tmp_path):
    base = ["imitate", reacher_run / "run", reacher_run / "demos", "--demo-counts", "1", "--methods", "switching-p"]
    base += ["--rollouts", 2, "--preset", "tiny", "--no-progress", "--seed", 3]
    assert nvae(*base, "--out", tmp_path / "a", "--json", tmp_path / "a.json") == 0
    assert nvae(*base, "--no-ceiling", "--out", tmp_path / "b", "--json", tmp_path / "b.json") == 0
    with_ceiling, without = (json.loads((tmp_path / f"{k}.json").read_text())["rows"] for k in "ab")
    assert [r["method"] for r in with_ceiling] == ["demonstrator"] * 2 + ["switching-p"] * 2
    assert [r["rewards"] for r in without] == [r["rewards"] for r in with_ceiling[2:]]
    assert nvae(*base, "--no-ceiling", "--noise-std", 0.5, "--out", tmp_path / "c", "--json", tmp_path / "c.json") == 0
    assert [r["noise"] for r in json.loads((tmp_path / "c.json").read_text())["rows"]] == [0.0, 0.5]


@pytest.mark.parametrize(
    "change, message",
    [
        ({"--demo-counts": "0"}, "--demo-counts must be positive"),
        ({"--demo-counts": "1,7"}, "asks for 7 demonstrations"),
        ({"--methods": "switching-p,dagger"}, "--methods must be among"),
        ({"--components": "many"}, "--components must be a number or 'auto'"),
        ({"--rollouts": "0"}, "--rollouts must be at least 1"),
        ({"--noise-std": "0"}, "--noise-std must be positive"),
        ({"--lstm-iterations": "0"}, "--lstm-iterations must be at least 1"),
        ({"--lstm-lr": "0"}, "--lstm-lr must be positive"),
        ({"--lstm-input-noise": "-0.1"}, "--lstm-input-noise must not be negative"),
    ],
)
def test_bad_flags_fail_in_one_line_and_write_nothing(reacher_run, tmp_path, capsys, change, message):
    flags = {"--demo-counts": "1", "--methods": "switching-p", "--components": "3", "--rollouts": "2"}
    flags.update(change)
    out = tmp_path / "out"
    args = [
        "imitate",
        reacher_run / "run",
        reacher_run / "demos",
        *[x for kv in flags.items() for x in kv],
        "--preset",
        "tiny",
        "--out",
        out,
    ]
    assert nvae(*args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_demos_folder_without_demonstrations_and_other_environments(reacher_run, tmp_path, capsys):
    base = ["--demo-counts", "1", "--preset", "tiny", "--out", tmp_path / "out"]
    assert nvae("imitate", reacher_run / "run", reacher_run / "data", *base) == 2
    assert "holds no demonstrations" in capsys.readouterr().err
    assert nvae("imitate", reacher_run / "run", tmp_path / "missing", *base) == 2
    assert "no such data file" in capsys.readouterr().err
    pm = tmp_path / "pm"
    assert nvae("collect", "point_mass", "--episodes", 4, "--steps", 10, "--out", pm / "data", "--no-progress") == 0
    assert (
        nvae(
            "train", pm / "data", "--out", pm / "run", "--epochs", 1, "--batch-size", 4, "--window", 5, "--no-progress"
        )
        == 0
    )
    capsys.readouterr()
    assert nvae("imitate", pm / "run", reacher_run / "demos", *base) == 2
    assert "imitation's task (Table 1) is the reacher's" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_control_on_the_reacher_reports_task_precision(reacher_run, tmp_path):
    out = tmp_path / "control.json"
    assert nvae("control", reacher_run / "run", "--episodes", 2, "--steps", 3, "--gains", "8", "--json", out) == 0
    res = json.loads(out.read_text())["controllers"]["P"]
    t = res["task_precision"]
    assert t["mean_end_effector_error"] >= 0 and 0 <= t["reward_condition_share"] <= 1
    assert all(set(e["task"]) == {"end_effector_error", "speed", "reward_condition"} for e in res["episodes"])
