"""``nvae``: collect, train, eval, control and demo from the command line.

Every command takes ``--seed``; commands that produce numbers take ``--json PATH``.
User errors print one line (``nvae: error: ...``) and exit with status 2.
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

from .errors import UserError
from .io import check_output
from .protocol import EVAL_SEED, P_GAINS, PID_GAINS, SWEEP_DATA_SEED, VALIDATION_CONTROL_SEED


class _Defaults(argparse.ArgumentDefaultsHelpFormatter):
    """Adds ``(default: X)`` only where the help does not state its default and there is one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, argparse.SUPPRESS) or action.default is False:
            return text
        return super()._get_help_string(action)


class _Examples(_Defaults, argparse.RawDescriptionHelpFormatter):
    """Defaults as :class:`_Defaults`, and the epilog's examples printed line by line."""


_EXAMPLES = """examples:
  nvae demo point_mass                                   collect -> train -> eval -> control, one command
  nvae collect reacher --episodes 200 --steps 100 --seed 1 --out DATA
  nvae train DATA --out RUN --seed 1                     trains, or resumes RUN from its last checkpoint
  nvae eval RUN && nvae control RUN --episodes 50        the latent's figures; P / PID from pixels
  nvae sweep reacher --seeds 3 --first-seed 51 --jobs 2  three training seeds on one data set
  nvae config reacher --preset default --changed        the settings a run gets, and where each comes from
  nvae reproduce --budget quick                          every figure and table of the paper, one report
each command: nvae COMMAND --help"""


def _add_seed(p: argparse.ArgumentParser, default: int = 0) -> None:
    p.add_argument("--seed", type=int, default=default, help="random seed")


def _add_jobs(p: argparse.ArgumentParser) -> None:
    p.add_argument("--jobs", type=int, default=1, help="runs at a time, each in a process of its own on one thread")


def _parser() -> argparse.ArgumentParser:
    from . import __version__
    from .envs import names
    from .models import ALL_MODELS, MODELS

    fmt = _Defaults
    # no prefix matching anywhere: `nvae sweep ENV --seed 3` must not be read as `--seeds 3`
    p = argparse.ArgumentParser(
        prog="nvae",
        description=__doc__.splitlines()[0],
        epilog=_EXAMPLES,
        formatter_class=_Examples,
        allow_abbrev=False,
    )
    p.add_argument("--version", action="version", version=f"nvae {__version__}")
    sub = p.add_subparsers(
        dest="command",
        required=True,
        metavar="COMMAND",
        parser_class=functools.partial(argparse.ArgumentParser, allow_abbrev=False),
    )

    c = sub.add_parser("collect", help="record random-action rollouts", formatter_class=fmt)
    c.add_argument("env", help=f"environment: {', '.join(names())}")
    c.add_argument("--episodes", type=int, default=200, help="number of episodes")
    c.add_argument("--steps", type=int, default=100, help="actions per episode (frames = steps + 1)")
    c.add_argument(
        "--action-hold",
        type=int,
        default=1,
        metavar="K",
        help="apply each random action for K steps (default: 1, a new action every step)",
    )
    c.add_argument(
        "--limit-margin",
        type=float,
        default=0.0,
        metavar="D",
        help="within D of a position bound (radians for the reacher), point the random action away from it "
        "(default: 0, off)",
    )
    c.add_argument(
        "--demos",
        type=int,
        default=None,
        metavar="N",
        help="record N scripted demonstrations instead of random rollouts (reacher)",
    )
    c.add_argument("--out", required=True, type=Path, help="output directory (episodes.npz is written in it)")
    c.add_argument("--overwrite", action="store_true", help="replace an existing episodes.npz")
    _add_seed(c)

    t = sub.add_parser("train", help="train (or resume) a model on collected episodes", formatter_class=fmt)
    t.add_argument("data", type=Path, help="episodes.npz, or a directory holding one")
    t.add_argument("--out", required=True, type=Path, help="run directory; an existing run is resumed")
    t.add_argument(
        "--preset",
        help="a named profile over the environment's settings (see nvae config ENV --preset P): default or tiny "
        "(the budget's epochs and KL schedule, as nvae demo uses), or small-data (Appendix B's PR2 settings: fixed "
        "transition A = 0, B = 0, C = 1, KL(q || N(0, 1)) at weight 1, batches of 20 frames, the last 100 + 100 "
        "frames of every episode held out for validation and test, 300 epochs); flags given win "
        "(default: none, the settings' defaults and the environment's)",
    )
    _add_train_args(t)

    e = sub.add_parser("eval", help="latent-space figures and correlations on held-out rollouts", formatter_class=fmt)
    e.add_argument("run", type=Path, help="run directory")
    e.add_argument("--episodes", type=int, default=20, help="held-out episodes to collect")
    e.add_argument("--steps", type=int, default=100, help="steps per held-out episode")
    e.add_argument("--json", type=Path, help="write the results here")
    e.add_argument("--device", default="cpu", help="cpu or cuda")
    _add_seed(e, EVAL_SEED)

    k = sub.add_parser("control", help="PID control from pixels to random goal images", formatter_class=fmt)
    k.add_argument("run", type=Path, help="run directory")
    k.add_argument("--episodes", type=int, default=50, help="episodes")
    k.add_argument("--steps", type=int, default=50, help="control steps per episode")
    k.add_argument(
        "--gains",
        action="append",
        default=None,
        help=f"K_p[,K_i,K_d]; repeat to compare controllers (default: {PID_GAINS} and {P_GAINS} for P-only)",
    )
    k.add_argument("--no-anti-windup", action="store_true", help="integrate the error even while saturated (paper)")
    k.add_argument("--mpc", action="store_true", help="also run MPC with CEM planning in the latent space")
    k.add_argument("--cem-horizon", type=int, default=10, help="MPC planning horizon (steps)")
    k.add_argument("--cem-population", type=int, default=500, help="CEM samples per iteration")
    k.add_argument("--cem-elites", type=int, default=50, help="CEM elites refitted per iteration")
    k.add_argument("--cem-iterations", type=int, default=5, help="CEM iterations per control step")
    k.add_argument(
        "--units",
        default="range",
        choices=["range", "raw"],
        help="error in units of the latent's training range, or in raw latent units (paper)",
    )
    k.add_argument("--json", type=Path, help="write the results here")
    k.add_argument("--device", default="cpu", help="cpu or cuda")
    _add_seed(k, VALIDATION_CONTROL_SEED)

    g = sub.add_parser(
        "config", help="the settings a run of ENV gets, and where each value comes from", formatter_class=fmt
    )
    g.add_argument("env", help=f"environment: {', '.join(names())}")
    g.add_argument("--preset", default=None, help="default, tiny or small-data (default: none, as nvae train)")
    g.add_argument("--model", default=None, choices=ALL_MODELS, help="latent model (default: newtonian)")
    g.add_argument(
        "--set", action="append", default=[], metavar="SECTION.NAME=VALUE", help="override a setting, as in nvae sweep"
    )
    g.add_argument("--changed", action="store_true", help="only the settings that differ from the defaults")
    g.add_argument("--json", type=Path, help="also write the settings and their sources here")

    d = sub.add_parser("demo", help="collect -> train -> eval -> control on a CPU budget", formatter_class=fmt)
    d.add_argument("env", help=f"environment: {', '.join(names())}")
    d.add_argument("--out", type=Path, default=None, help="demo directory (default: runs/demo_ENV)")
    d.add_argument("--preset", default="default", help="default or tiny (seconds-long, for tests)")
    d.add_argument("--epochs", type=int, default=None, help="training epochs in place of the preset's")
    d.add_argument("--json", type=Path, help="write the summary here")
    d.add_argument("--device", default="cpu", help="cpu or cuda")
    _add_seed(d)

    m = sub.add_parser(
        "compare", help="every model on the same data: the controllability contrast", formatter_class=fmt
    )
    m.add_argument("env", help=f"environment: {', '.join(names())}")
    m.add_argument("--out", type=Path, default=None, help="report directory (default: runs/compare_ENV)")
    m.add_argument("--preset", default="default", help="default or tiny")
    m.add_argument("--epochs", type=int, default=None, help="training epochs in place of the preset's")
    m.add_argument(
        "--episodes", type=int, default=None, help="random training episodes in place of the preset's (the paper: 1000)"
    )
    m.add_argument("--models", nargs="+", default=list(MODELS), choices=ALL_MODELS, help="models to compare")
    m.add_argument("--seeds", type=int, default=1, help="training seeds per model: --seed, --seed + 1, ...")
    m.add_argument(
        "--control-seed",
        type=int,
        default=VALIDATION_CONTROL_SEED,
        help=f"seed of the control goals; {VALIDATION_CONTROL_SEED} is the validation seed the settings were chosen on",
    )
    m.add_argument("--json", type=Path, help="also write the report's data here")
    m.add_argument("--device", default="cpu", help="cpu or cuda")
    _add_jobs(m)
    _add_seed(m)

    w = sub.add_parser("sweep", help="train K seeds on the same data; table of quality per seed", formatter_class=fmt)
    w.add_argument("env", help=f"environment: {', '.join(names())}")
    w.add_argument("--seeds", type=int, default=5, help="number of training seeds")
    w.add_argument("--first-seed", type=int, default=0, help="first training seed")
    w.add_argument("--data-seed", type=int, default=SWEEP_DATA_SEED, help="seed of the shared training data")
    w.add_argument(
        "--control-seed", type=int, default=VALIDATION_CONTROL_SEED, help="seed of the control starts and goals"
    )
    w.add_argument("--out", type=Path, default=None, help="sweep directory (default: runs/sweep_ENV)")
    w.add_argument("--preset", default="default", help="default or tiny")
    w.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.NAME=VALUE",
        help="override a setting for every seed, e.g. newtonian.decoder=deconv or train.kl_start=0",
    )
    w.add_argument(
        "--model",
        default="newtonian",
        choices=ALL_MODELS,
        help="the model every seed trains (fixed-newtonian: A = 0, B = 0, constant C)",
    )
    w.add_argument("--json", type=Path, help="also write the table's data here")
    w.add_argument("--device", default="cpu", help="cpu or cuda")
    _add_jobs(w)

    i = sub.add_parser(
        "imitate",
        help="imitation from demonstrations: switching P-controllers, LSTM, GAIL (Table 1)",
        formatter_class=fmt,
    )
    i.add_argument("run", type=Path, help="a trained reacher run directory")
    i.add_argument("demos_dir", metavar="DEMOS", type=Path, help="folder written by 'nvae collect reacher --demos N'")
    i.add_argument("--demos", default="1,10,100", help="demonstration counts, one table row each")
    i.add_argument("--methods", default="switching-p,lstm,gail", help="methods: switching-p, lstm, gail")
    i.add_argument("--rollouts", type=int, default=100, help="rollouts per cell of the table")
    i.add_argument(
        "--components",
        default="3",
        help="mixture components, or 'auto' (held-out likelihood; BIC for one demonstration; on ten reacher "
        "demonstrations it picks 6 and the FSM stalls, docs/imitation.md)",
    )
    i.add_argument("--gate", default="linear", choices=["linear", "mlp"], help="pi(x): linear softmax (paper) or MLP")
    i.add_argument(
        "--gain",
        default="coupled",
        choices=["coupled", "diagonal", "full"],
        help="K_n: floored diagonal plus ridge-penalised couplings, the diagonal alone, or unconstrained",
    )
    i.add_argument("--entropy-weight", type=float, default=0.0, help="weight of the batch-wise entropy term L^ENT")
    i.add_argument(
        "--no-ordered-start",
        action="store_true",
        help="fit the mixture from k-means++ starts only, without the start cut from the demonstrations' time order",
    )
    i.add_argument(
        "--noise-std",
        type=float,
        help="std of the action noise of the noisy rollouts (default: Appendix B's 0.25)",
    )
    i.add_argument(
        "--no-ceiling",
        action="store_true",
        help="do not score the scripted demonstrator (Table 1's ceiling row: 200 rollouts from the true state)",
    )
    i.add_argument("--lstm-iterations", type=int, default=2000, help="the LSTM's full-batch Adam steps")
    i.add_argument("--lstm-lr", type=float, default=3e-3, help="the LSTM's learning rate")
    i.add_argument(
        "--lstm-input-noise",
        type=float,
        default=0.0,
        help="std of noise added to the LSTM's normalised latent inputs in training (0: none)",
    )
    i.add_argument("--gail-episodes", type=int, default=5000, help="GAIL generator episodes (paper: 5000)")
    i.add_argument("--gail-demos", default="100", help="demonstration counts at which GAIL is trained")
    i.add_argument("--preset", default="default", choices=["default", "tiny"], help="tiny: seconds, for tests")
    i.add_argument("--out", type=Path, default=Path("runs/imitate"), help="output directory")
    i.add_argument("--json", type=Path, help="also write the results here")
    i.add_argument("--device", default="cpu", help="cpu or cuda: where the run's encoder runs")
    _add_seed(i)

    r = sub.add_parser(
        "reproduce", help="every figure and table of the paper, run or reused, in one report", formatter_class=fmt
    )
    r.add_argument(
        "--budget",
        default="quick",
        choices=["quick", "full", "tiny"],
        help="quick: about 75 min on a 2-core CPU; full: every model on every environment at the "
        "demo budgets (many hours); tiny: seconds, for tests",
    )
    r.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="report directory")
    r.add_argument(
        "--report-only", action="store_true", help="write the report from the steps finished so far, run none"
    )
    r.add_argument("--jobs", type=int, default=1, help="runs at a time in each nvae compare step (its --jobs)")
    r.add_argument(
        "--reuse-stale",
        action="store_true",
        help="reuse a step finished by other code (the report marks it stale), not rerun it",
    )
    _add_seed(r)

    x = sub.add_parser(
        "export",
        help="the encoder as ONNX or TorchScript plus policy.json, for a robot stack",
        description="Runs on the CPU (no --device): the bundle is traced and checked on the CPU runtime it is for.",
        formatter_class=fmt,
    )
    x.add_argument("run", type=Path, help="a trained run directory")
    x.add_argument(
        "--out",
        type=Path,
        required=True,
        help="policy folder to write (encoder + policy.json); replaces only an empty folder or a complete "
        "earlier export, swapped in once the new one is checked",
    )
    x.add_argument(
        "--format",
        default="onnx",
        choices=["onnx", "torchscript"],
        help="encoder format; a TorchScript encoder runs code from its file when loaded, so load one "
        "(LatentPIDPolicy(..., allow_torchscript=True)) only from a trusted source",
    )
    x.add_argument("--gains", default=PID_GAINS, help="PID gains K_p[,K_i,K_d] stored in policy.json")
    x.add_argument(
        "--benchmark", action="store_true", help="time frame -> action on one thread for --seconds, on the run's frames"
    )
    x.add_argument("--seconds", type=float, default=10.0, help="length of the benchmark loop")
    x.add_argument("--json", type=Path, help="write the check and benchmark here")
    _add_seed(x)

    im = sub.add_parser(
        "import", help="recorded episodes (frames and actions, no true state) into DATA", formatter_class=fmt
    )
    im.add_argument(
        "src",
        type=Path,
        help='folder with meta.json ({"dt": seconds}) and one subfolder per episode holding frames/ '
        "(T+1 images of one size, in the order of the number in their names: 0.png, 1.png, ..., 10.png) and "
        "actions.npy or actions.csv (T rows)",
    )
    im.add_argument(
        "--minari", action="store_true", help="SRC is a Minari dataset (local id or folder) of RGB image observations"
    )
    im.add_argument("--dt", type=float, help="with --minari: seconds between frames (Minari stores none)")
    im.add_argument("--out", type=Path, required=True, help="data directory to write episodes.npz into")
    im.add_argument("--crop", help="x0,y0,x1,y1: crop every frame to this box (pixels) before the resize to 64x64")
    im.add_argument("--length", type=int, help="cut episodes into consecutive pieces of this many steps")
    im.add_argument("--overwrite", action="store_true", help="replace an existing episodes.npz")
    _add_seed(im)

    m = sub.add_parser(
        "dmp", help="path following with a DMP in the latent space, from pixels (Fig. 7)", formatter_class=fmt
    )
    m.add_argument("run", type=Path, help="a trained point_mass or fetch run directory")
    m.add_argument(
        "--demo",
        default="visual",
        choices=["visual", "latent"],
        help="visual: an episode of the robot moving along the path, encoded; latent: the path drawn in the "
        "first two latent coordinates (the paper's)",
    )
    m.add_argument("--path", default="g", choices=["g"], help="the demonstrated path's shape")
    m.add_argument(
        "--demo-episodes",
        type=Path,
        help="with --demo visual: a recorded episodes file whose first episode is the demonstration "
        "(instead of the scripted one)",
    )
    m.add_argument("--start-offsets", default="0,0.05", help="distances (m) the rollouts' starts are moved by")
    m.add_argument("--rollouts", type=int, default=10, help="rollouts per start offset")
    m.add_argument("--steps", type=int, default=100, help="steps of the demonstration (the paper: 100)")
    m.add_argument("--dims", help="latent coordinates the forcing term shapes, e.g. 0,1 (all if not given)")
    m.add_argument("--weights", type=int, default=50, help="basis functions of the forcing term per coordinate")
    m.add_argument("--omega-dt", type=float, default=0.5, help="stiffness of the DMP's PD part: omega * dt")
    m.add_argument(
        "--action",
        default="model",
        choices=["model", "raw"],
        help="model: the action the learned transition needs for the DMP's acceleration; raw: the "
        "acceleration itself (the paper)",
    )
    m.add_argument("--preset", default="default", choices=["default", "tiny"], help="tiny: seconds, for tests")
    m.add_argument("--out", type=Path, default=Path("runs/dmp"), help="output directory")
    m.add_argument("--json", type=Path, help="also write the results here")
    m.add_argument("--device", default="cpu", help="cpu or cuda: where the run's model runs")
    _add_seed(m)
    for command in sub.choices.values():  # every command: bars are drawn only on a terminal anyway
        command.add_argument("--no-progress", action="store_true", help="no progress bars (a log line per epoch stays)")
    return p


def _add_train_args(t: argparse.ArgumentParser) -> None:
    from .models.newtonian import NewtonianConfig
    from .train.config import TrainConfig

    tc, nc = TrainConfig(), NewtonianConfig()
    from .models import ALL_MODELS

    t.add_argument("--model", default="newtonian", choices=ALL_MODELS, help="latent model")
    t.add_argument("--epochs", type=int, default=tc.epochs, help="passes over the data")
    t.add_argument("--minutes", type=float, default=None, help="wall-clock cap, checked after each epoch")
    t.add_argument("--batch-size", type=int, default=tc.batch_size, help="windows per batch")
    t.add_argument("--window", type=int, default=tc.window, help="frames per window")
    t.add_argument("--lr", type=float, default=tc.lr, help="Adam learning rate")
    t.add_argument("--kl-start", type=float, default=tc.kl_start, help="epoch where KL annealing starts")
    t.add_argument("--kl-end", type=float, default=tc.kl_end, help="epoch where the KL weight reaches 1")
    t.add_argument(
        "--kl-low",
        type=float,
        default=None,
        help=f"KL weight before --kl-start (default: the environment's setting, else {tc.kl_low})",
    )
    t.add_argument(
        "--restarts",
        type=int,
        default=None,
        help=f"start again with a new seed, at most this many times, when the run fails the early check "
        f"(default: the environment's setting, else {tc.restarts})",
    )
    t.add_argument(
        "--reflect-flipped",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="at the early check, mirror a latent axis that the action moves the wrong way "
        f"(default: the environment's setting, else {tc.reflect_flipped})",
    )
    t.add_argument("--restart-epoch", type=int, default=tc.restart_epoch, help="epoch after which the early check runs")
    t.add_argument(
        "--starts",
        type=int,
        default=None,
        help="train this many starts to --select-epoch and continue the one whose decoder uses its latent most "
        f"(no true state needed; default: the environment's setting, else {tc.starts}: one run)",
    )
    t.add_argument(
        "--select-epoch", type=int, default=tc.select_epoch, help="epoch at which one of the --starts is chosen"
    )
    t.add_argument(
        "--restart-weak-ratio",
        type=float,
        default=None,
        help="at the early check, restart when the action moves an axis less than this fraction of the strongest "
        f"axis (default: the environment's setting, else {tc.restart_weak_ratio}: off)",
    )
    t.add_argument("--encoder", default=nc.encoder, choices=["conv", "keypoints"], help="encoder network")
    t.add_argument("--decoder", default=nc.decoder, choices=["broadcast", "deconv"], help="decoder network")
    t.add_argument(
        "--decoder-std",
        type=float,
        default=None,
        help=f"std of p(I | x) (default: the environment's setting, else {nc.decoder_std})",
    )
    t.add_argument(
        "--transition-std",
        type=float,
        default=None,
        help=f"std of the transition prior (default: the environment's setting, else {nc.transition_std})",
    )
    t.add_argument(
        "--transition-std-per",
        default=None,
        choices=["unit", "spread"],
        help="units of --transition-std: latent units (unit, the paper) or a fraction of each latent axis's running "
        f"spread (default: the environment's setting, else {nc.transition_std_per})",
    )
    t.add_argument(
        "--horizon",
        type=int,
        default=nc.horizon,
        help=f"prediction steps in the ELBO (default: {nc.horizon}, Appendix B; needs --window >= 2 + horizon)",
    )
    t.add_argument(
        "--action-gain-init",
        type=float,
        default=None,
        help="initial dt^2 C, latent units per unit action per step (0: PyTorch's default init; "
        f"default: the environment's setting, else {nc.action_gain_init})",
    )
    t.add_argument(
        "--action-gain-min",
        type=float,
        default=None,
        help=f"floor on dt^2 C (default: the environment's setting, else {nc.action_gain_min}: none)",
    )
    t.add_argument(
        "--action-gain-per",
        default=None,
        choices=["unit", "spread"],
        help="units of --action-gain-init and --action-gain-min: latent units (unit, the paper) or fractions "
        f"of each latent axis's running spread (default: the environment's setting, else {nc.action_gain_per})",
    )
    t.add_argument(
        "--latent-scale-init",
        default=None,
        action=argparse.BooleanOptionalAction,
        help="rescale the fresh encoder so that its latent moves --action-gain-init per frame of the training "
        f"episodes (default: the environment's setting, else {nc.latent_scale_init})",
    )
    t.add_argument(
        "--action-gain-min-spread",
        type=float,
        default=None,
        help="floor on dt^2 C as a fraction of each latent axis's running spread, added to --action-gain-min "
        f"(default: the environment's setting, else {nc.action_gain_min_spread}: none)",
    )
    t.add_argument(
        "--transition-warmup",
        type=int,
        default=None,
        help="epochs at the start during which A, B, C stay at 0, -1 and --action-gain-init / dt^2 "
        f"(default: the environment's setting, else {nc.transition_warmup}: none)",
    )
    t.add_argument(
        "--damping-max",
        type=float,
        default=None,
        help=f"bound on dt |B| (default: the environment's setting, else {nc.damping_max}: none)",
    )
    t.add_argument(
        "--velocity-from",
        default=nc.velocity_from,
        choices=["samples", "means"],
        help="first prediction's v_t from posterior samples (the paper) or means",
    )
    t.add_argument("--standard-normal-kl", type=float, default=nc.standard_normal_kl, help="weight of KL(q||N(0,1))")
    t.add_argument(
        "--val-frames",
        type=int,
        default=tc.val_frames,
        help="frames at the end of every episode held out for a validation ELBO each epoch",
    )
    t.add_argument(
        "--test-frames",
        type=int,
        default=tc.test_frames,
        help="frames after the validation frames left out of training for scoring",
    )
    t.add_argument("--device", default=tc.device, help="cpu or cuda")
    _add_seed(t)
    # A flag not given is None, so that settings.resolve can tell `--epochs 16` from no flag (a preset
    # or the environment's setting then applies); the help still shows the built-in default.
    for action in t._actions:
        if action.dest in ("device", "seed", "help", "data", "out", "preset") or action.default is None:
            continue
        if "default" not in (action.help or ""):
            action.help = f"{action.help} (default: {action.default})"
        action.default = None


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from . import commands, progress

    progress.set_enabled(not args.no_progress)
    try:  # an output that cannot be written fails now, not after the work
        for flag, folder in (("out", True), ("json", False)):
            if getattr(args, flag, None) is not None:
                check_output(getattr(args, flag), f"--{flag}", folder)
        return getattr(commands, "import_" if args.command == "import" else args.command)(args) or 0
    except UserError as e:
        print(f"nvae {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"nvae {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
