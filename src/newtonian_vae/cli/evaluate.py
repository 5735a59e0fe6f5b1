"""``nvae eval`` (the latent against the true state), ``nvae control`` (P / PID and MPC from pixels)
and ``nvae config`` (a run's settings and their sources)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..configs import ALL_MODELS, CEMConfig
from ..control.pid import PIDGains
from ..envs import UnknownEnvironment, env_class, names
from ..errors import UserError
from ..io import write_result
from ..presets import profile
from ..protocol import DEFAULT_GAINS, EVAL_SEED, P_GAINS, PID_GAINS, VALIDATION_CONTROL_SEED
from ..provenance import stamped
from .common import add_seed, check_device, command, gains, positive_int


def add_eval(sub) -> None:
    e = command(sub, "eval")
    e.add_argument("run", type=Path, help="run directory")
    e.add_argument("--episodes", type=positive_int, default=20, help="held-out episodes to collect")
    e.add_argument("--steps", type=positive_int, default=100, help="steps per held-out episode")
    e.add_argument("--json", type=Path, help="write the results here")
    e.add_argument("--device", default="cpu", help="cpu or cuda")
    add_seed(e, EVAL_SEED)
    e.set_defaults(handler=eval_)


def eval_(args: argparse.Namespace) -> int:
    from ..workflow import evaluate_run

    result = evaluate_run(Path(args.run), args.episodes, args.steps, args.seed, check_device(args.device))
    for m in result["axes"]:
        print(f"latent axis {m['axis']} <-> true {m['coordinate']}: correlation {m['correlation']:+.4f}")
    print(f"best linear map from latent to position: RMS error {result['linear_fit_rmse']:.4f}")
    for i in result["axes_against_action"]:
        print(
            f"warning: latent axis {i} accelerates against action {i} on held-out episodes "
            f"({result['action_response'][i][i]:+.3g} per unit action); P-control along it diverges"
        )
    if "weak_response" in result:
        weak = ", ".join(f"{w:.1%}" for w in result["weak_response"])
        print(f"frames where the action's local effect on each axis is weak or reversed (< 1/4 of its mean): {weak}")
    r2 = ", ".join(f"{v:.4f}" for v in result["cubic_fit_r2"])
    print(f"latent axes as cubic polynomials of the true position: R^2 {r2}")
    if "fold" in result:
        f = result["fold"]
        print(
            f"latent orientation over a {f['grid'][0]}x{f['grid'][1]} grid of true positions: folded on "
            f"{f['folded_fraction']:.1%}, nearly flat (< 0.2 of the median Jacobian) on {f['weak_fraction']:.1%}"
        )
    print("figures: " + ", ".join(result["figures"]))
    if args.json:
        write_result(args.json, args.command, stamped(result))
    return 0


def add_control(sub) -> None:
    k = command(sub, "control")
    k.add_argument("run", type=Path, help="run directory")
    k.add_argument("--episodes", type=positive_int, default=50, help="episodes")
    k.add_argument("--steps", type=positive_int, default=50, help="control steps per episode")
    k.add_argument(
        "--gains",
        type=gains,
        action="append",
        default=None,
        help=f"K_p[,K_i,K_d], each >= 0; repeat to compare controllers, e.g. --gains {P_GAINS} --gains {PID_GAINS} "
        f"(default: {PID_GAINS} and {P_GAINS} for P-only)",
    )
    k.add_argument("--no-anti-windup", action="store_true", help="integrate the error even while saturated (paper)")
    k.add_argument("--mpc", action="store_true", help="also run MPC with CEM planning in the latent space")
    k.add_argument("--cem-horizon", type=positive_int, default=10, help="MPC planning horizon (steps)")
    k.add_argument("--cem-population", type=positive_int, default=500, help="CEM samples per iteration")
    k.add_argument("--cem-elites", type=positive_int, default=50, help="CEM elites refitted per iteration")
    k.add_argument("--cem-iterations", type=positive_int, default=5, help="CEM iterations per control step")
    k.add_argument(
        "--units",
        default="range",
        choices=["range", "raw"],
        help="error in units of the latent's training range, or in raw latent units (paper)",
    )
    k.add_argument("--json", type=Path, help="write the results here")
    k.add_argument("--device", default="cpu", help="cpu or cuda")
    add_seed(k, VALIDATION_CONTROL_SEED)
    k.set_defaults(handler=control)


def control(args: argparse.Namespace) -> int:
    from ..workflow import control_run

    gains = args.gains or [PIDGains.parse(g) for g in DEFAULT_GAINS]
    mpc = None
    if args.mpc:
        try:
            mpc = CEMConfig(args.cem_horizon, args.cem_population, args.cem_elites, args.cem_iterations)
        except ValueError as e:
            raise UserError(str(e).replace("cem.", "--cem-")) from None
    result = control_run(
        Path(args.run),
        gains,
        args.episodes,
        args.steps,
        args.seed,
        not args.no_anti_windup,
        args.units,
        check_device(args.device),
        mpc,
    )
    for label, res in result["controllers"].items():
        print(
            f"{label}: success {100 * res['success_rate']:.0f}% of {len(res['episodes'])} episodes "
            f"(final distance < {res['threshold']:g}), mean final distance {res['mean_final_distance']:.4f}, "
            f"{1e3 * res['seconds_per_step']:.1f} ms per step"
        )
        if res.get("task_precision"):
            t = res["task_precision"]
            print(
                f"{label}: task precision: mean end-effector error {t['mean_end_effector_error']:.4f}, "
                f"{100 * t['reward_condition_share']:.0f}% end within the task's reward condition"
            )
    print("figures: " + ", ".join(result["figures"]))
    if args.json:
        write_result(args.json, args.command, stamped(result))
    return 0


def add_config(sub) -> None:
    g = command(sub, "config")
    g.add_argument("env", help=f"environment: {', '.join(names())}")
    g.add_argument("--preset", default=None, help="default, tiny or small-data (default: none, as nvae train)")
    g.add_argument("--model", default=None, choices=ALL_MODELS, help="latent model (default: newtonian)")
    g.add_argument(
        "--set", action="append", default=[], metavar="SECTION.NAME=VALUE", help="override a setting, as in nvae sweep"
    )
    g.add_argument("--changed", action="store_true", help="only the settings that differ from the defaults")
    g.add_argument("--json", type=Path, help="also write the settings and their sources here")
    g.set_defaults(handler=config)


def config(args: argparse.Namespace) -> int:
    """Print the resolved settings of a run of ``args.env`` with the source of each value."""
    from ..settings import parse_overrides, resolve

    try:
        cls = env_class(args.env)
    except UnknownEnvironment as e:
        raise UserError(str(e)) from None
    resolved = resolve(
        env=args.env,
        dt=cls.dt,
        action_dim=cls.action_dim,
        image_size=cls.image_size,
        data="DATA",
        preset=args.preset,
        flags={"model": args.model} if args.model else {},
        overrides=parse_overrides(args.set),
    )
    model = resolved.config.model
    rows = [r for r in resolved.rows() if not args.changed or r[2] != "default"]
    width = max((len(k) for k, _, _ in rows), default=0)
    print(f"settings of a {model} run on {args.env}" + (f", preset {args.preset}" if args.preset else ""))
    shared = f" ({profile(args.env)}'s presets and settings)" if profile(args.env) != args.env else ""
    print(f"  environment {args.env}, revision {cls.revision}{shared}: {cls.departures or 'as the paper'}")
    if not rows:
        print("  every setting is at its default")
    for key, value, source in rows:
        print(f"  {key:<{width}}  {value!s:<16}  {source}")
    if args.json:
        write_result(
            args.json,
            args.command,
            {
                "env": args.env,
                "environment": {
                    "revision": cls.revision,
                    "profile": profile(args.env),
                    "departures": cls.departures,
                },
                "preset": args.preset,
                "model": model,
                "settings": {k: {"value": v, "source": s} for k, v, s in rows},
            },
        )
    return 0
