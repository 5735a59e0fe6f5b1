"""The output guard (io.py): nvae replaces only what it wrote, for the same kind of result; a run
folder has one writer."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from newtonian_vae.cli import main
from newtonian_vae.errors import UserError
from newtonian_vae.io import (
    FOLDER_MARK,
    check_result_file,
    claim_folder,
    folder_lock,
    recorded_in,
    replace_outputs,
    write_result,
)
from newtonian_vae.train.run_files import read_checkpoint
from tests.fuzz import examples


def _one_line_error(capsys, argv) -> str:
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_json_onto_a_runs_checkpoint_or_data_is_refused_before_the_work(tmp_path, capsys, tiny_pm_run):
    """`nvae eval RUN --json RUN/checkpoint.pt` used to exit 0 with a JSON where the model was."""
    run = tmp_path / "run"
    shutil.copytree(tiny_pm_run, run)
    data = Path(json.loads((run / "config.json").read_text())["data"]) / "episodes.npz"
    before, data_before = _snapshot(run), data.read_bytes()
    for target in (run / "checkpoint.pt", run / "config.json", data):
        err = _one_line_error(capsys, ["eval", run, "--json", target, "--episodes", 2, "--steps", 5])
        assert f"--json {target}: exists and is a file nvae did not write" in err
    assert _snapshot(run) == before and data.read_bytes() == data_before


def test_a_result_is_replaced_only_by_the_command_that_wrote_it(tmp_path, capsys):
    path = tmp_path / "r.json"
    write_result(path, "control", {"controllers": {}})
    check_result_file(path, "control")  # its own result: replaced
    with pytest.raises(UserError, match="is a result of nvae control; nvae replaces only its own nvae eval"):
        check_result_file(path, "eval")
    err = _one_line_error(capsys, ["eval", tmp_path / "no_run", "--json", path])
    assert "a result of nvae control" in err
    assert json.loads(path.read_text()) == {"controllers": {}, "written_by": "nvae control"}


# Any file a user may have at the --json path: bytes, text, JSON of any shape, or results that name a writer.
_contents = st.one_of(
    st.binary(max_size=300),
    st.text(max_size=100).map(str.encode),
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.text(max_size=8),
        lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=8), c, max_size=3),
        max_leaves=8,
    ).map(lambda v: json.dumps(v).encode()),
    st.builds(
        lambda w, extra: json.dumps({**extra, "written_by": w}).encode(),
        st.sampled_from(["nvae control", "nvae eval", "nvae", "control", "NVAE CONTROL", ""]) | st.text(max_size=12),
        st.dictionaries(st.text(max_size=6), st.integers(), max_size=3),
    ),
)


@examples(60)
@given(content=_contents)
def test_fuzz_a_file_at_the_json_path_is_never_changed_unless_the_command_wrote_it(tmp_path_factory, content):
    tmp_path = tmp_path_factory.mktemp("json")
    path = tmp_path / "out.json"
    path.write_bytes(content)
    try:
        check_result_file(path, "control")
        refused = False
    except UserError as e:
        refused = True
        assert "\n" not in str(e)
    try:
        ours = json.loads(content).get("written_by") == "nvae control"
    except (ValueError, AttributeError, UnicodeDecodeError):
        ours = False
    assert refused != ours
    # Through the CLI (the run is missing, so an accepted path ends in that one-line error): never changed.
    assert main(["control", str(tmp_path / "no_run"), "--json", str(path), "--no-progress"]) == 2
    assert path.read_bytes() == content


def test_a_folder_with_a_users_files_is_refused_and_left_as_it_was(tmp_path, capsys):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    (user / "goals.png").write_bytes(b"my figure")
    with pytest.raises(UserError, match="holds files \\(goals.png, notes.txt\\) and no record of an nvae segment"):
        claim_folder(user, "segment", legacy=recorded_in("segmentation.json"))
    err = _one_line_error(capsys, ["demo", "point_mass", "--out", user])
    assert "and no record of an nvae demo that made them" in err
    assert _snapshot(user) == {"goals.png": b"my figure", "notes.txt": b"mine"}


def test_a_marked_folder_is_reused_only_by_its_kind_and_settings(tmp_path):
    out = tmp_path / "d"
    claim_folder(out, "demo", {"preset": "tiny", "seed": 0})
    claim_folder(out, "demo", {"preset": "tiny", "seed": 0})  # the same: reused
    with pytest.raises(UserError, match="other settings: preset 'tiny' \\(now 'default'\\)"):
        claim_folder(out, "demo", {"preset": "default", "seed": 0})
    with pytest.raises(UserError, match="is an nvae demo folder, not a compare folder"):
        claim_folder(out, "compare", {"preset": "tiny", "seed": 0})
    # An earlier release's folder: recognised by its result file, compared on what that file recorded.
    old = tmp_path / "old"
    old.mkdir()
    (old / "summary.json").write_text(json.dumps({"env": "point_mass", "preset": "tiny", "seed": 0}))
    legacy = recorded_in("summary.json", "env", "preset", "seed")
    with pytest.raises(UserError, match="preset 'tiny' \\(now 'default'\\)"):
        claim_folder(old, "demo", {"env": "point_mass", "preset": "default", "seed": 0, "epochs": 16}, legacy=legacy)
    claim_folder(old, "demo", {"env": "point_mass", "preset": "tiny", "seed": 0, "epochs": 2}, legacy=legacy)
    assert json.loads((old / FOLDER_MARK).read_text())["kind"] == "demo"


_names = st.sampled_from(["a.txt", "goals.png", "summary.json", "report.json", FOLDER_MARK, "run", "x.npz"])


@examples(60)
@given(
    files=st.dictionaries(_names, st.binary(max_size=40), max_size=4),
    kind=st.sampled_from(["demo", "compare"]),
    key=st.dictionaries(st.sampled_from(["preset", "seed"]), st.integers(0, 2), max_size=2),
)
def test_fuzz_claiming_a_folder_changes_no_existing_file(tmp_path_factory, files, kind, key):
    out = tmp_path_factory.mktemp("claim")
    for name, content in files.items():
        (out / name).write_bytes(content)
    before = _snapshot(out)
    try:
        claim_folder(out, kind, key, legacy=recorded_in("summary.json", "preset", "seed"))
    except UserError as e:
        assert "\n" not in str(e)
        assert _snapshot(out) == before
        return
    after = _snapshot(out)
    assert {k: v for k, v in after.items() if k != FOLDER_MARK} == {k: v for k, v in before.items() if k != FOLDER_MARK}
    if FOLDER_MARK in before:
        assert after[FOLDER_MARK] == before[FOLDER_MARK]


def test_stale_outputs_of_an_earlier_call_are_removed_and_nothing_else(tmp_path):
    (tmp_path / "trajectories_P.png").write_bytes(b"old P")
    (tmp_path / "mine.png").write_bytes(b"user")
    replace_outputs(tmp_path, ["convergence.png", "trajectories_PID.png"], earlier=("trajectories_*.png",))
    assert not (tmp_path / "trajectories_P.png").exists() and (tmp_path / "mine.png").exists()
    (tmp_path / "trajectories_P.png").write_bytes(b"new P")
    replace_outputs(tmp_path, ["trajectories_P.png"])
    assert (tmp_path / "trajectories_P.png").exists() and (tmp_path / "mine.png").exists()


def test_a_folder_lock_refuses_a_second_writer(tmp_path):
    with folder_lock(tmp_path / "run"):
        with pytest.raises(UserError, match=f"another nvae process \\(pid {os.getpid()}\\) is writing it"):
            with folder_lock(tmp_path / "run"):
                pass
    with folder_lock(tmp_path / "run"):  # released
        pass


@pytest.mark.slow
def test_two_trainings_on_one_run_the_second_refuses_and_a_third_resumes_after_a_kill(tmp_path, tiny_data_file):
    """Two processes: the first trains, the second refuses in one line; after a kill -9 of the first,
    a third resumes from its checkpoint."""
    run = tmp_path / "run"
    argv = [sys.executable, "-m", "newtonian_vae.cli", "train", str(tiny_data_file), "--out", str(run)]
    argv += ["--batch-size", "4", "--window", "5", "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    first = subprocess.Popen([*argv, "--epochs", "400"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 120
        while not (run / "checkpoint.pt").exists():
            assert first.poll() is None and time.time() < deadline, first.stderr.read().decode()
            time.sleep(0.2)
        second = subprocess.run([*argv, "--epochs", "400"], env=env, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        err = second.stderr.strip()
        assert len(err.splitlines()) == 1 and f"another nvae process (pid {first.pid}) is writing it" in err
    finally:
        first.kill()
        first.wait()
    done = read_checkpoint(run / "checkpoint.pt")["epoch"]
    third = subprocess.run([*argv, "--epochs", str(done + 2)], env=env, capture_output=True, text=True, timeout=300)
    assert third.returncode == 0, third.stderr
    assert "resum" in third.stdout + third.stderr
