"""The steps of ``nvae reproduce``: each a project command with its arguments, per budget, and the key
that says whether a finished step is still valid (its command and the code version)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from ..protocol import (
    NOISE_CURVE,
    STANDIN_REPRODUCE_SEED,
    TEST_CONTROL_SEED,
    TEST_DEMO_SEED,
    TEST_ROLLOUT_SEED,
    run_dir,
)
from ..provenance import settings_key

PAPER = "Jaques, Burke, Hospedales, CVPR 2021"


@dataclass(frozen=True)
class Step:
    """One command of the reproduction. ``minutes``: its expected wall time on a 2-core CPU."""

    name: str
    argv: tuple[str, ...]
    minutes: float
    module: str = "newtonian_vae.cli"
    needs: tuple[str, ...] = ()

    def command(self) -> str:
        prog = "nvae" if self.module == "newtonian_vae.cli" else f"python -m {self.module}"
        return " ".join([prog, *self.argv])

    def flag(self, name: str) -> list[str] | None:
        """The words after ``name`` in ``argv``, up to the next flag; ``None`` where it is not given."""
        if name not in self.argv:
            return None
        words = []
        for word in self.argv[self.argv.index(name) + 1 :]:
            if word.startswith("--"):
                break
            words.append(word)
        return words


# Flags a step's recorded command may spell as an earlier release did: (command, old) -> new.
_RENAMED = {
    ("compare", "--seeds"): "--seed-count",
    ("compare", "--episodes"): "--train-episodes",
    ("imitate", "--demos"): "--demo-counts",
}


#: Flags (each with one value) that say where a step's runs are made, not what they are: ``--jobs`` and
#: ``--launcher`` with its Slurm flags (``nvae compare``).
WHERE_FLAGS = ("--jobs", "--launcher", "--partition", "--gpus-per-run", "--time-limit", "--slurm-folder")


def same_results(command: str) -> str:
    """A step's command less :data:`WHERE_FLAGS` (``--jobs N``, ``--launcher slurm ...``), which change its
    wall time and where its runs are made, not its settings: a step finished with one number of jobs or
    one launcher is reused with another. Flags renamed since the step ran read as their new names."""
    words = command.split()
    name = words[1] if len(words) > 1 else ""
    words = [_RENAMED.get((name, w), w) for w in words]
    for i in range(len(words) - 1, -1, -1):
        if words[i] in WHERE_FLAGS:
            del words[i : i + 2]
    return " ".join(words)


@dataclass
class Budget:
    name: str
    steps: list[Step] = field(default_factory=list)
    #: The environment of the run the DMP uses (its ``contrast_ENV`` step's NewtonianVAE).
    dmp_env: str = "point_mass"

    @property
    def contrast(self) -> tuple[str, ...]:
        """Environments of the controllability contrast, each an ``nvae compare`` report in OUT/ENV."""
        return tuple(s.name.removeprefix("contrast_") for s in self.steps if s.name.startswith("contrast_"))


def _compare(
    env: str,
    out: Path,
    seed: int,
    minutes: float,
    models=(),
    epochs=None,
    seeds=1,
    episodes=None,
    jobs: int = 1,
    launcher: tuple[str, ...] = (),
) -> Step:
    argv = ["compare", env, "--seed", str(seed), "--seed-count", str(seeds), "--control-seed", str(TEST_CONTROL_SEED)]
    argv += ["--jobs", str(jobs)] if jobs > 1 else []
    argv += list(launcher)
    argv += ["--epochs", str(epochs)] if epochs else []
    argv += ["--train-episodes", str(episodes)] if episodes else []
    argv += ["--models", *models] if models else []
    argv += ["--out", str(out / env), "--json", str(out / "results" / f"contrast_{env}.json")]
    return Step(f"contrast_{env}", tuple(argv), minutes)


def first_run(out: Path, env: str, model: str, seed: int) -> Path:
    return run_dir(out / env, model, seed)


def noise_step(noise_std: float) -> str:
    """The name of the Table 1 step at action-noise std ``noise_std`` (Table 1's own is ``table1``)."""
    return f"table1_noise_{noise_std:g}"


def budget(
    name: str, out: Path, seed: int = 0, preset: str = "default", jobs: int = 1, launcher: tuple[str, ...] = ()
) -> Budget:
    """The steps of budget ``quick`` (its wall time from a fresh clone on a 2-core CPU: docs/reproduce.md,
    "Result (quick budget, seed 0, from a fresh clone)"; each quick step's estimate is its time there), ``full``
    (the demo budgets on every environment and model, the paper's 1,000 sequences on the point mass
    and the reacher: many hours), or ``tiny`` (seconds, for tests). ``jobs``: runs at a time in each
    ``nvae compare`` step (``--jobs``); ``launcher``: the ``--launcher`` flags of each (its runs as jobs)."""
    out = Path(out)
    if name not in ("quick", "full", "tiny"):
        raise UserError(f"--budget must be quick or full, got {name!r}")
    tiny = name == "tiny"
    b = Budget(name)
    all_models = ("newtonian", "full-newtonian", "e2c", "vae")
    if name == "full":
        contrast = [
            _compare("point_mass", out, seed, 600, all_models, seeds=3, episodes=1000, jobs=jobs, launcher=launcher),
            _compare("reacher", out, seed, 900, all_models, episodes=1000, jobs=jobs, launcher=launcher),
            _compare("fetch", out, seed, 360, all_models, jobs=jobs, launcher=launcher),
        ]
        demos, counts, methods, rollouts, standin_epochs = 100, "1,10,100", "switching-p,lstm,gail", 100, 300
        b.dmp_env = "fetch"
    else:
        epochs_pm, epochs_reacher = (1, 1) if tiny else (10, 20)
        contrast = [
            _compare("point_mass", out, seed, 94, all_models, epochs=epochs_pm, jobs=jobs, launcher=launcher),
            _compare("reacher", out, seed, 20, ("newtonian",), epochs=epochs_reacher, jobs=jobs, launcher=launcher),
        ]
        demos, counts, methods, rollouts, standin_epochs = 10, "1,10", "switching-p,lstm", 20, 100
        if tiny:
            demos, counts, rollouts, standin_epochs = 2, "1,2", 2, 1
    if tiny:
        contrast = [Step(s.name, (*s.argv, "--preset", "tiny"), 0.2) for s in contrast]
    b.steps += contrast
    reacher_run = first_run(out, "reacher", "newtonian", seed)
    b.steps.append(
        Step(
            "reacher_demos",
            (
                "collect",
                "reacher",
                "--demos",
                str(demos),
                "--steps",
                "100",
                "--seed",
                str(TEST_DEMO_SEED + seed),
                "--out",
                str(out / "reacher_demos"),
            ),
            0.1 if tiny else demos * 0.02,
        )
    )
    # Table 1 at Appendix B's noise, then the same rollouts (seed, starts) at the noise curve's levels
    for step_name, noise in [("table1", None), *((noise_step(s), s) for s in NOISE_CURVE)]:
        imitate = [
            "imitate",
            str(reacher_run),
            str(out / "reacher_demos"),
            "--demo-counts",
            counts,
            "--methods",
            methods if noise is None else methods.replace(",gail", ""),
            "--rollouts",
            str(rollouts),
            "--seed",
            str(TEST_ROLLOUT_SEED + seed),
            "--out",
            str(out / step_name),
            "--json",
            str(out / "results" / f"{step_name}.json"),
            "--no-progress",
        ]
        imitate += [] if noise is None else ["--noise-std", f"{noise:g}"]
        imitate += ["--preset", "tiny"] if tiny else []
        b.steps.append(
            Step(
                step_name,
                tuple(imitate),
                0.3 if tiny else (15 if name == "full" else 3),
                needs=("contrast_reacher", "reacher_demos"),
            )
        )
    b.steps.append(
        Step(
            "standin",
            (
                "--seed",
                str(STANDIN_REPRODUCE_SEED + seed),
                "--epochs",
                str(standin_epochs),
                "--out",
                str(out / "standin"),
                "--json",
                str(out / "results" / "standin.json"),
            ),
            0.3 if tiny else standin_epochs * 0.056,
            module="newtonian_vae.standin",
        )
    )
    dmp_run = first_run(out, b.dmp_env, "newtonian", seed)
    # the full budget also runs the paper's own variant (the path drawn in the latent, the DMP's
    # acceleration fed as the action): evidence beside Fig. 7's verdict, which judges the default
    variants = [("visual", "visual", "model"), ("latent", "latent", "model"), ("latent_raw", "latent", "raw")]
    for tag, demo, action in variants if name == "full" else variants[:1]:
        argv = [
            "dmp",
            str(dmp_run),
            "--demo",
            demo,
            "--path",
            "g",
            "--start-offsets",
            "0,0.05",
            "--rollouts",
            "2" if tiny else "10",
            "--seed",
            str(seed),
            "--out",
            str(out / f"dmp_{tag}"),
            "--json",
            str(out / "results" / f"dmp_{tag}.json"),
        ]
        argv += ["--action", "raw"] if action == "raw" else []  # model: nvae dmp's default
        argv += ["--preset", "tiny"] if tiny else []
        b.steps.append(Step(f"dmp_{tag}", tuple(argv), 0.2 if tiny else 1, needs=(f"contrast_{b.dmp_env}",)))
    return b


def step_key(step: Step, version: dict) -> str:
    """The key a finished step is reused on: its command less ``--jobs`` and the code version
    (:func:`provenance.code_version`)."""
    return settings_key({"command": same_results(step.command())}, version)


def made_by(record: dict) -> str:
    return (record.get("code") or {}).get("version") or "unrecorded code"
