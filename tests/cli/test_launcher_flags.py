"""``--launcher`` and its Slurm flags on nvae sweep and compare: each bad value or combination refused in
one line naming the flag, exit status 2, before any work (no folder made)."""

import shutil

import pytest

from newtonian_vae.cli import main


def _refusal(capsys, tmp_path, *args) -> str:
    out = tmp_path / "out"
    assert main([*map(str, args), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert not out.exists()
    return err.strip()


@pytest.mark.parametrize("command", [["sweep", "point_mass"], ["compare", "point_mass"], ["reproduce"]])
@pytest.mark.parametrize(
    "flags, message",
    [
        (["--partition", "gpu"], "--partition is for --launcher slurm (this is --launcher local)"),
        (["--gpus-per-run", "1"], "--gpus-per-run is for --launcher slurm"),
        (["--launcher", "submitit-local", "--time-limit", "5"], "--time-limit is for --launcher slurm"),
        (["--slurm-folder", "logs"], "--slurm-folder is for --launcher slurm"),
        (["--launcher", "submitit-local", "--jobs", "2"], "--jobs is for --launcher local"),
        (["--launcher", "pbs"], "--launcher: invalid choice: 'pbs'"),
        (["--launcher", "slurm", "--gpus-per-run", "-1"], "--gpus-per-run must not be negative, got -1"),
        (["--launcher", "slurm", "--time-limit", "0"], "--time-limit must be at least 1, got 0"),
        (["--launcher", "slurm", "--time-limit", "1.5"], "--time-limit must be a whole number, got 1.5"),
        (["--launcher", "slurm", "--partition", "a b"], "--partition must be a Slurm partition name"),
        (["--launcher", "slurm", "--partition", ""], "--partition must be a Slurm partition name"),
    ],
)
def test_launcher_flags_are_refused_in_one_line(command, flags, message, tmp_path, capsys):
    assert message in _refusal(capsys, tmp_path, *command, *flags)


@pytest.mark.parametrize("command", [["sweep", "point_mass"], ["compare", "point_mass"]])
def test_cuda_on_slurm_needs_a_gpu_per_run(command, tmp_path, capsys):
    err = _refusal(capsys, tmp_path, *command, "--launcher", "slurm", "--device", "cuda")
    assert "--device cuda with --launcher slurm needs --gpus-per-run 1" in err


@pytest.mark.skipif(shutil.which("sbatch") is not None, reason="a Slurm machine")
def test_slurm_without_sbatch_is_refused_before_any_work(tmp_path, capsys):
    err = _refusal(capsys, tmp_path, "sweep", "point_mass", "--launcher", "slurm", "--partition", "gpu")
    assert "--launcher slurm: no sbatch on this machine's PATH" in err


def test_a_slurm_job_asks_for_one_cpu_the_gpus_the_time_and_the_partition(tmp_path):
    """The sbatch script submitit writes for a run's job (its own function, given the parameters of ours)."""
    from submitit.slurm.slurm import _make_sbatch_string

    from newtonian_vae.jobs import Launcher, slurm_parameters

    launcher = Launcher("slurm", tmp_path, "gpu", 1, 120)
    script = _make_sbatch_string(command="python -m x", folder=tmp_path, **slurm_parameters(launcher, "e2c seed 3"))
    for line in ("--job-name=nvae-e2c-seed-3", "--partition=gpu", "--time=120", "--gpus-per-node=1",
                 "--cpus-per-task=1", "--ntasks-per-node=1", "--nodes=1", "--signal=USR2@90"):  # fmt: skip
        assert f"#SBATCH {line}\n" in script, line
    cpu = _make_sbatch_string(command="x", folder=tmp_path, **slurm_parameters(Launcher("slurm", tmp_path), "s"))
    assert "--partition" not in cpu and "gpus" not in cpu and "#SBATCH --time=60\n" in cpu
